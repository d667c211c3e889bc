// Loads a .gltf/.glb envmotion wrote with three.js's GLTFLoader, plays its animation with an
// AnimationMixer at every sample time, and compares world joint positions with the CSV envmotion
// wrote (frame,time,<Joint>_x,_y,_z,...). Also skins every bone-tip vertex of the bone mesh with
// three.js and compares it with the child joint's position. Tolerance: 1e-4 x scale metres.
// Default: one CSV row per glTF sample, played at the sample times. With `csv-times` the mixer
// plays each row's `time` instead (rows from `envmotion bvh convert --fps` at a higher rate: then
// three.js interpolates between samples and envmotion's slerp/lerp resampling must agree).
// usage: node gltf_threejs.mjs FILE.gltf|FILE.glb POSITIONS.csv SCALE [csv-times]
import { readFileSync } from 'node:fs';
import { AnimationMixer, LoopOnce, Vector3 } from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';

const [gltfPath, csvPath, scaleText, mode] = process.argv.slice(2);
const atCsvTimes = mode === 'csv-times';
const tol = 1e-4 * Number(scaleText);
const fail = (msg) => { console.error(`gltf_threejs: ${msg}`); process.exit(1); };

// three's FileLoader (which fetches the base64 data URI) reports progress with the DOM's
// ProgressEvent, which node lacks: a minimal stand-in.
if (typeof globalThis.ProgressEvent === 'undefined') {
  globalThis.ProgressEvent = class ProgressEvent extends Event {
    constructor(type, init = {}) { super(type); Object.assign(this, init); }
  };
}

const raw = readFileSync(gltfPath);
const data = gltfPath.toLowerCase().endsWith('.glb')
  ? raw.buffer.slice(raw.byteOffset, raw.byteOffset + raw.byteLength)
  : raw.toString('utf8');
const gltf = await new Promise((resolve, reject) => new GLTFLoader().parse(data, '', resolve, reject))
  .catch((e) => fail(`GLTFLoader failed: ${e?.stack ?? e}`));

const lines = readFileSync(csvPath, 'utf8').trim().split(/\r?\n/);
const header = lines[0].split(',');
const rows = lines.slice(1).map((l) => l.split(',').map(Number));

// Node index -> three.js object, through the loader's own bookkeeping.
const json = gltf.parser.json;
const objects = new Map();
gltf.scene.traverse((o) => {
  const a = gltf.parser.associations.get(o);
  if (a && a.nodes !== undefined) objects.set(a.nodes, o);
});
const jointNodes = json.skins[0].joints;
const joints = jointNodes.map((n) => {
  const name = json.nodes[n].name;
  const ix = header.indexOf(`${name}_x`);
  if (ix < 0) fail(`joint ${name} missing from ${csvPath}`);
  if (!objects.has(n)) fail(`node ${n} (${name}) not in the loaded scene`);
  return { name, ix, obj: objects.get(n) };
});

if (gltf.animations.length !== 1) fail(`expected 1 animation, found ${gltf.animations.length}`);
const clip = gltf.animations[0];
const times = clip.tracks[0].times;
const timeCol = header.indexOf('time');
if (atCsvTimes) {
  if (timeCol < 0) fail(`${csvPath} has no time column`);
  const last = rows[rows.length - 1][timeCol];
  if (last > times[times.length - 1] || rows.length <= times.length)
    fail(`csv-times: expected more rows than the ${times.length} samples within ${times[times.length - 1]} s, found ${rows.length} up to ${last} s`);
} else if (times.length !== rows.length) {
  fail(`frame count differs: three.js ${times.length}, envmotion ${rows.length}`);
}
let skinned = null;
gltf.scene.traverse((o) => { if (o.isSkinnedMesh) skinned = o; });
if (!skinned) fail('no SkinnedMesh in the scene');
if (skinned.skeleton.bones.length !== joints.length) fail(`skeleton has ${skinned.skeleton.bones.length} bones, expected ${joints.length}`);

// Bone-tip vertices: bind position equal to a child joint's bind position (from its inverse bind matrix).
const bindPos = skinned.skeleton.boneInverses.map((m) => new Vector3(-m.elements[12], -m.elements[13], -m.elements[14]));
const posAttr = skinned.geometry.getAttribute('position');
const skinIndex = skinned.geometry.getAttribute('skinIndex');
const tips = [];
const v = new Vector3();
for (let i = 0; i < posAttr.count; ++i) {
  v.fromBufferAttribute(posAttr, i);
  const j = skinIndex.getX(i);
  skinned.skeleton.bones[j].children.forEach((child) => {
    const c = skinned.skeleton.bones.indexOf(child);
    if (c >= 0 && v.distanceTo(bindPos[c]) < 1e-6 && bindPos[c].distanceTo(bindPos[j]) > 1e-6) tips.push({ vertex: i, joint: c });
  });
}
if (tips.length === 0) fail('no bone-tip vertices found in the mesh');

const mixer = new AnimationMixer(gltf.scene);
const action = mixer.clipAction(clip);
action.setLoop(LoopOnce, 1);
action.clampWhenFinished = true;
action.play();

let worst = 0, worstAt = '', worstSkin = 0, compared = 0;
const p = new Vector3();
for (let f = 0; f < rows.length; ++f) {
  mixer.setTime(atCsvTimes ? rows[f][timeCol] : times[f]);
  gltf.scene.updateMatrixWorld(true);
  for (const jt of joints) {
    jt.obj.getWorldPosition(p);
    const r = rows[f];
    const d = Math.hypot(p.x - r[jt.ix], p.y - r[jt.ix + 1], p.z - r[jt.ix + 2]);
    if (d > worst) { worst = d; worstAt = `frame ${f} joint ${jt.name}`; }
    ++compared;
  }
  if (f % 10 === 0) {
    skinned.skeleton.update();
    for (const t of tips) {
      skinned.getVertexPosition(t.vertex, p);
      skinned.localToWorld(p);
      const jt = joints[t.joint], r = rows[f];
      worstSkin = Math.max(worstSkin, Math.hypot(p.x - r[jt.ix], p.y - r[jt.ix + 1], p.z - r[jt.ix + 2]));
    }
  }
}
console.log(`three.js GLTFLoader + AnimationMixer vs envmotion FK (${gltfPath.split('/').pop()}` +
            `${atCsvTimes ? `, interpolated at ${csvPath.split('/').pop()} times` : ''}): ${compared} joint positions over ` +
            `${rows.length} frames, ${joints.length} joints; max difference ${worst.toExponential(3)} m at ${worstAt}; ` +
            `${tips.length} skinned bone tips: max ${worstSkin.toExponential(3)} m (tolerance ${tol.toExponential(3)} m)`);
process.exit(worst <= tol && worstSkin <= tol ? 0 : 1);
