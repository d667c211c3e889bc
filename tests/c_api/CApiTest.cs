// The C ABI from C# through P/Invoke (blittable float arrays, IntPtr handles), as Unity calls a
// native plugin: load, joint names, the corridor run against the C++ driver's reference output,
// errors, NaN input and the Unity conversion of docs/c_api.md. Compiled with mcs, run under mono.
// usage: mono CApiTest.exe MODEL.emw REFERENCE.txt
// SPDX-License-Identifier: MIT
using System;
using System.Globalization;
using System.IO;
using System.Runtime.InteropServices;

[StructLayout(LayoutKind.Sequential)]
public struct EmFrameInfo {
    public ulong frame;
    public uint flags;
    public uint held_inputs;
    public float head_height;
    public float network_root_height;
    public float ground_offset;
    public int crouched;
    public int sensor_on_count;
    public int reserved;
}

static class Em {
    const string Lib = "envmotion_c";
    public const int Ok = 0, ErrorInvalidArgument = 1, ErrorIo = 2;
    public const uint FlagInputHeld = 1, FlagRootHeld = 2, FlagSensorOn = 8;

    // Strings come back as IntPtr: the marshaller must not free the library's static/owned text.
    [DllImport(Lib)] public static extern IntPtr em_version();
    [DllImport(Lib)] public static extern IntPtr em_last_error();
    [DllImport(Lib)] public static extern int em_last_status();
    [DllImport(Lib)] public static extern IntPtr em_upper_joint_name(UIntPtr i);
    [DllImport(Lib)] public static extern IntPtr em_model_load(string path);
    [DllImport(Lib)] public static extern void em_model_destroy(IntPtr model);
    [DllImport(Lib)] public static extern IntPtr em_driver_create(string path);
    [DllImport(Lib)] public static extern IntPtr em_driver_create_shared(IntPtr model);
    [DllImport(Lib)] public static extern void em_driver_destroy(IntPtr driver);
    [DllImport(Lib)] public static extern UIntPtr em_driver_joint_count(IntPtr driver);
    [DllImport(Lib)] public static extern IntPtr em_driver_joint_name(IntPtr driver, UIntPtr i);
    [DllImport(Lib)] public static extern int em_driver_joint_parent(IntPtr driver, UIntPtr i);
    [DllImport(Lib)] public static extern UIntPtr em_driver_input_size(IntPtr driver);
    [DllImport(Lib)] public static extern UIntPtr em_driver_locomotion_input_count(IntPtr d);
    [DllImport(Lib)] public static extern int em_driver_set_scene_boxes(IntPtr driver, float[] minXyz, float[] maxXyz, UIntPtr count, float floorHeight);
    [DllImport(Lib)] public static extern int em_driver_step(IntPtr driver, float[] upperQuats, float[] upperConfidence, float rootX, float rootZ,
                                                             float headingRad, [Out] float[] outLocalQuats, [Out] float[] outWorldPositions, out EmFrameInfo info);
    [DllImport(Lib)] public static extern int em_driver_world_rotations(IntPtr driver, [Out] float[] outWorldQuats);
    [DllImport(Lib)] public static extern int em_driver_reset(IntPtr driver);
    [DllImport(Lib)] public static extern int em_driver_force_sensor(IntPtr driver, int enable, float value);

    public static string Str(IntPtr p) { return p == IntPtr.Zero ? null : Marshal.PtrToStringAnsi(p); }
    public static string LastError() { return Str(em_last_error()); }
}

static class CApiTest {
    static int checks = 0, failures = 0;

    static void Check(bool ok, string what) {
        ++checks;
        if (!ok) {
            ++failures;
            Console.Error.WriteLine("CHECK failed: " + what + " (last error: '" + Em.LastError() + "')");
        }
    }

    // tests/c_api/c_api_pattern.h, re-typed: double arithmetic, one rounding to float.
    static readonly float[] BoxMin = { 1.05f, 0.0f, -1.0f, -1.25f, 0.0f, -1.0f, -1.05f, 1.25f, 3.6f };
    static readonly float[] BoxMax = { 1.25f, 2.6f, 12.0f, -1.05f, 2.6f, 12.0f, 1.05f, 2.6f, 5.6f };
    const int Frames = 200;

    static void AxisAngle(double ax, double ay, double az, double angle, float[] q, int j) {
        double s = Math.Sin(0.5 * angle);
        q[4 * j] = (float)Math.Cos(0.5 * angle);
        q[4 * j + 1] = (float)(ax * s);
        q[4 * j + 2] = (float)(ay * s);
        q[4 * j + 3] = (float)(az * s);
    }

    static void Frame(int t, float[] q, out float rootX, out float rootZ, out float heading) {
        double ph = 0.2 * t;
        for (int j = 0; j < 17; ++j) { q[4 * j] = 1; q[4 * j + 1] = 0; q[4 * j + 2] = 0; q[4 * j + 3] = 0; }
        AxisAngle(1, 0, 0, 0.05 * Math.Sin(ph), q, 1);
        AxisAngle(1, 0, 0, 0.5 * Math.Sin(ph), q, 5);
        AxisAngle(1, 0, 0, 0.5 * Math.Cos(ph), q, 9);
        AxisAngle(0, 0, 1, -1.2, q, 4);
        AxisAngle(0, 0, 1, 1.2, q, 8);
        rootX = 0;
        rootZ = (float)(0.04 * t);
        heading = 0;
    }

    static bool AllFinite(float[] v) {
        foreach (float x in v)
            if (float.IsNaN(x) || float.IsInfinity(x)) return false;
        return true;
    }

    // The conversion of docs/c_api.md (envmotion -> Unity), on (w, x, y, z) / (x, y, z) arrays.
    static void ToUnityPosition(float[] p, int j, out float x, out float y, out float z) { x = -p[3 * j]; y = p[3 * j + 1]; z = p[3 * j + 2]; }
    static void ToUnityRotation(float[] q, int j, double[] u) { u[0] = q[4 * j]; u[1] = q[4 * j + 1]; u[2] = -q[4 * j + 2]; u[3] = -q[4 * j + 3]; }
    static void Mul(double[] a, double[] b, double[] r) {
        r[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
        r[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
        r[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
        r[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    }

    static int Main(string[] args) {
        if (args.Length != 2) {
            Console.Error.WriteLine("usage: CApiTest.exe MODEL.emw REFERENCE.txt");
            return 2;
        }
        string modelPath = args[0], refPath = args[1];
        Console.WriteLine("envmotion C API " + Em.Str(Em.em_version()) + " from C# (Mono " + Environment.Version + ", " + IntPtr.Size * 8 + "-bit)");
        Check(Marshal.SizeOf(typeof(EmFrameInfo)) == 40, "EmFrameInfo is 40 bytes like em_frame_info");
        Check(Em.Str(Em.em_upper_joint_name((UIntPtr)0)) == "SpineBase", "upper joint 0 is SpineBase");
        Check(Em.em_upper_joint_name((UIntPtr)17) == IntPtr.Zero, "upper joint 17 does not exist");

        // Errors: a missing file names the file; a null handle is an error, not a crash.
        Check(Em.em_driver_create("/nonexistent/missing_from_csharp.emw") == IntPtr.Zero, "missing model gives null");
        Check(Em.em_last_status() == Em.ErrorIo, "missing model: EM_ERROR_IO");
        Check(Em.LastError().Contains("missing_from_csharp.emw"), "the message names the file");
        Console.WriteLine("missing model: " + Em.LastError());
        float[] q = new float[17 * 4];
        EmFrameInfo info;
        Check(Em.em_driver_step(IntPtr.Zero, q, null, 0, 0, 0, null, null, out info) == Em.ErrorInvalidArgument, "step on a null driver");
        Check(Em.LastError().Contains("driver is NULL"), "null driver message");

        // Shared model, names.
        IntPtr model = Em.em_model_load(modelPath);
        Check(model != IntPtr.Zero, "em_model_load");
        if (model == IntPtr.Zero) return 1;
        IntPtr d = Em.em_driver_create_shared(model);
        Em.em_model_destroy(model);  // the driver keeps it alive
        Check(d != IntPtr.Zero, "em_driver_create_shared");
        if (d == IntPtr.Zero) return 1;
        int J = (int)(ulong)Em.em_driver_joint_count(d);
        Check(J == 31, "31 joints");
        // 101 = the paper's inputs (17 x 3 pose values + 50 sensor cells); the default model adds its locomotion inputs.
        Check((ulong)Em.em_driver_input_size(d) == 101 + (ulong)Em.em_driver_locomotion_input_count(d), "101 + locomotion inputs");
        Check((ulong)Em.em_driver_locomotion_input_count(d) == 12, "12 locomotion inputs");
        Check(Em.Str(Em.em_driver_joint_name(d, (UIntPtr)0)) == "Hips", "joint 0 is Hips");
        bool head = false;
        for (int j = 0; j < J; ++j) head |= Em.Str(Em.em_driver_joint_name(d, (UIntPtr)j)) == "Head";
        Check(head, "a Head joint");
        Check(Em.em_driver_joint_parent(d, (UIntPtr)0) == -1, "root parent -1");

        // A bad box (min > max on y of box 1) is rejected, then the corridor is set.
        float[] badMin = { 0, 0, 0, 0, 0, 0 }, badMax = { 1, 1, 1, 1, -1, 1 };
        Check(Em.em_driver_set_scene_boxes(d, badMin, badMax, (UIntPtr)2, 0) == Em.ErrorInvalidArgument && Em.LastError().Contains("box 1"), "bad box");
        Check(Em.em_driver_set_scene_boxes(d, BoxMin, BoxMax, (UIntPtr)3, 0) == Em.Ok, "corridor boxes");

        // The corridor run against the C++ driver (reference written by c_api_reference).
        string[] lines = File.ReadAllLines(refPath);
        Check(lines.Length == Frames + 1 && lines[0] == "envmotion-c-api-reference 1 joints " + J + " frames " + Frames, "reference header");
        float[] lq = new float[J * 4], wp = new float[J * 3];
        double worstQ = 0, worstP = 0;
        int mismatched = 0, sensorFrames = 0;
        for (int t = 0; t < Frames && t + 1 < lines.Length; ++t) {
            float rx, rz, h;
            Frame(t, q, out rx, out rz, out h);
            Check(Em.em_driver_step(d, q, null, rx, rz, h, lq, wp, out info) == Em.Ok, "step " + t);
            string[] f = lines[t + 1].Split(' ');
            if (info.frame != ulong.Parse(f[0]) || info.flags != uint.Parse(f[1]) || info.sensor_on_count != int.Parse(f[4])) ++mismatched;
            for (int k = 0; k < 4 * J; ++k) worstQ = Math.Max(worstQ, Math.Abs(lq[k] - (float)double.Parse(f[8 + k], CultureInfo.InvariantCulture)));
            for (int k = 0; k < 3 * J; ++k) worstP = Math.Max(worstP, Math.Abs(wp[k] - (float)double.Parse(f[8 + 4 * J + k], CultureInfo.InvariantCulture)));
            if ((info.flags & Em.FlagSensorOn) != 0) ++sensorFrames;
        }
        Console.WriteLine("C# vs C++ driver over " + Frames + " frames: worst |dq| " + worstQ + ", |dp| " + worstP + " m, info mismatches " + mismatched +
                          ", sensor on in " + sensorFrames + " frames");
        Check(mismatched == 0 && worstQ <= 1e-6 && worstP <= 1e-6, "C# outputs equal the C++ driver's");
        Check(sensorFrames > 20 && sensorFrames < Frames, "the ceiling is seen part of the way");

        // Unity conversion on the last frame: world = parent world * local survives the conversion.
        float[] wq = new float[J * 4];
        Check(Em.em_driver_world_rotations(d, wq) == Em.Ok, "world rotations");
        double worstU = 0;
        double[] a = new double[4], b = new double[4], c = new double[4], r = new double[4];
        for (int j = 1; j < J; ++j) {
            int p = Em.em_driver_joint_parent(d, (UIntPtr)j);
            ToUnityRotation(wq, p, a);
            ToUnityRotation(lq, j, b);
            ToUnityRotation(wq, j, c);
            Mul(a, b, r);
            double dp = 0, dm = 0;
            for (int k = 0; k < 4; ++k) { dp = Math.Max(dp, Math.Abs(r[k] - c[k])); dm = Math.Max(dm, Math.Abs(r[k] + c[k])); }
            worstU = Math.Max(worstU, Math.Min(dp, dm));
        }
        float ux, uy, uz;
        ToUnityPosition(wp, 0, out ux, out uy, out uz);
        Check(worstU < 1e-5, "converted world rotations compose (worst " + worstU + ")");
        Check(ux == -wp[0] && uy == wp[1] && uz == wp[2], "position conversion");

        // NaN input: held and flagged, outputs finite.
        q[4 * 5 + 1] = float.NaN;
        Check(Em.em_driver_step(d, q, null, float.NaN, 8.0f, 0, lq, wp, out info) == Em.Ok, "NaN step");
        Check((info.flags & Em.FlagInputHeld) != 0 && (info.held_inputs & (1u << 5)) != 0 && (info.flags & Em.FlagRootHeld) != 0, "NaN flagged");
        Check(AllFinite(lq) && AllFinite(wp), "NaN: outputs finite");

        // Counterfactual switch and reset.
        Check(Em.em_driver_reset(d) == Em.Ok && Em.em_driver_force_sensor(d, 1, 0.0f) == Em.Ok, "reset + force sensor");
        Frame(0, q, out ux, out uz, out uy);
        Check(Em.em_driver_step(d, q, null, 0, 4.5f, 0, lq, wp, out info) == Em.Ok && info.frame == 1 && info.sensor_on_count == 0, "forced off under the ceiling");
        Check(Em.em_driver_force_sensor(d, 0, 0.0f) == Em.Ok && Em.em_driver_step(d, q, null, 0, 4.5f, 0, lq, wp, out info) == Em.Ok &&
              info.sensor_on_count > 0, "back to the scene");
        Em.em_driver_destroy(d);

        Console.WriteLine(checks + " checks, " + failures + " failures");
        return failures == 0 ? 0 : 1;
    }
}
