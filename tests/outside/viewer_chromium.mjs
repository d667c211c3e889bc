// Loads view.html pages written by the envmotion CLI in headless Chromium from file:// and checks
// them through the Chrome DevTools protocol (Node's WebSocket; no npm package):
//   - no exception, console error or error log entry while loading and driving the page;
//   - data-ready="1", data-frames / data-joints / joint names equal motion.csv's;
//   - window.envmotionViewer.position(frame, joint) and the drawn joint (drawnPosition after
//     setFrame) equal motion.csv's world positions within 1e-5 m at several frames, every joint;
//   - on the first page: screenshots at two frames differ from each other, and the figure shows:
//     hiding it changes >= 300 pixels, >= 85 % of them inside the figure's projected screen box.
// usage: node viewer_chromium.mjs CHROMIUM OUT_DIR PAGE.html=RUN0.csv[,RUN1.csv] [PAGE2.html=...]
// Screenshots go to OUT_DIR (view_a.png, view_b.png, and view_<page>.png of each page).
// SPDX-License-Identifier: MIT
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { basename, join, resolve } from 'node:path';
import { pathToFileURL } from 'node:url';
import { inflateSync } from 'node:zlib';

if (typeof WebSocket === 'undefined') {  // Node 20 needs the flag; 22+ has WebSocket built in
  const r = await new Promise((ok) => spawn(process.execPath, ['--experimental-websocket', ...process.argv.slice(1)], { stdio: 'inherit' })
    .on('exit', (code) => ok(code ?? 1)));
  process.exit(r);
}

const [chromium, outDir, ...specs] = process.argv.slice(2);
if (!chromium || !outDir || specs.length === 0) {
  console.error('usage: node viewer_chromium.mjs CHROMIUM OUT_DIR PAGE.html=RUN0.csv[,RUN1.csv] ...');
  process.exit(2);
}
const TOL = 1e-5;
// Page size: small keeps software rendering cheap; ENVMOTION_VIEWER_SIZE=1200x700 for the docs' screenshots.
const [W, H] = (process.env.ENVMOTION_VIEWER_SIZE || '960x540').split('x').map(Number);
const failures = [];
const fail = (m) => { failures.push(m); console.error('FAIL: ' + m); };
const t0 = Date.now();

// ---- motion.csv -----------------------------------------------------------------------------
function readMotionCsv(file) {
  const lines = readFileSync(file, 'utf8').trim().split(/\r?\n/);
  const header = lines[0].split(',');
  const names = header.filter((c) => c.endsWith('_x')).map((c) => c.slice(0, -2));
  const cols = names.map((n) => header.indexOf(n + '_x'));
  const rows = lines.slice(1).map((l) => l.split(',').map(Number));
  return { names, frames: rows.length, at: (f, j) => [rows[f][cols[j]], rows[f][cols[j] + 1], rows[f][cols[j] + 2]] };
}

// ---- PNG (8-bit RGB / RGBA, what Chromium writes) ------------------------------------------
function decodePng(buf) {
  let o = 8, w = 0, h = 0, type = 0;
  const idat = [];
  while (o < buf.length) {
    const len = buf.readUInt32BE(o), kind = buf.toString('ascii', o + 4, o + 8), body = buf.subarray(o + 8, o + 8 + len);
    if (kind === 'IHDR') {
      w = body.readUInt32BE(0); h = body.readUInt32BE(4); type = body[9];
      if (body[8] !== 8 || (type !== 2 && type !== 6) || body[12] !== 0) throw new Error('PNG: expected 8-bit RGB(A), non-interlaced');
    } else if (kind === 'IDAT') idat.push(body);
    o += 12 + len;
  }
  const bpp = type === 6 ? 4 : 3, stride = w * bpp, raw = inflateSync(Buffer.concat(idat)), px = new Uint8Array(w * h * 4);
  let prev = new Uint8Array(stride);
  for (let y = 0; y < h; ++y) {
    const ft = raw[y * (stride + 1)], line = raw.subarray(y * (stride + 1) + 1, (y + 1) * (stride + 1)), cur = new Uint8Array(stride);
    for (let x = 0; x < stride; ++x) {
      const a = x >= bpp ? cur[x - bpp] : 0, b = prev[x], c = x >= bpp ? prev[x - bpp] : 0;
      let p = 0;
      if (ft === 1) p = a; else if (ft === 2) p = b; else if (ft === 3) p = (a + b) >> 1;
      else if (ft === 4) { const q = a + b - c, pa = Math.abs(q - a), pb = Math.abs(q - b), pc = Math.abs(q - c); p = pa <= pb && pa <= pc ? a : pb <= pc ? b : c; }
      cur[x] = (line[x] + p) & 255;
    }
    for (let x = 0; x < w; ++x) for (let k = 0; k < 4; ++k) px[(y * w + x) * 4 + k] = k < bpp ? cur[x * bpp + k] : 255;
    prev = cur;
  }
  return { w, h, px };
}
function diffPixels(a, b, box) {
  let n = 0, inside = 0;
  for (let y = 0; y < a.h; ++y) for (let x = 0; x < a.w; ++x) {
    const i = (y * a.w + x) * 4;
    if (Math.max(Math.abs(a.px[i] - b.px[i]), Math.abs(a.px[i + 1] - b.px[i + 1]), Math.abs(a.px[i + 2] - b.px[i + 2])) > 24) {
      ++n;
      if (box && x >= box.x0 && x <= box.x1 && y >= box.y0 && y <= box.y1) ++inside;
    }
  }
  return { n, inside };
}

// ---- Chromium + DevTools protocol -----------------------------------------------------------
const userDir = mkdtempSync(join(tmpdir(), 'envmotion-chromium-'));
const browser = spawn(chromium, ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync', `--user-data-dir=${userDir}`,
  '--enable-unsafe-swiftshader', '--use-angle=swiftshader', '--remote-debugging-port=0', `--window-size=${W},${H}`, 'about:blank'],
  { stdio: ['ignore', 'ignore', 'pipe'] });
let browserErr = '';
browser.stderr.on('data', (d) => { browserErr += d; });
const cleanup = () => { try { browser.kill('SIGKILL'); } catch { /* gone */ } try { rmSync(userDir, { recursive: true, force: true }); } catch { /* busy */ } };
const timer = setTimeout(() => { fail('timed out after 120 s'); cleanup(); process.exit(1); }, 120000);

async function devtoolsUrl() {
  const f = join(userDir, 'DevToolsActivePort');
  for (let i = 0; i < 300; ++i) {
    if (existsSync(f)) {
      const [port, path] = readFileSync(f, 'utf8').split('\n');
      if (port && path) return `ws://127.0.0.1:${port}${path}`;
    }
    if (browser.exitCode !== null) break;
    await new Promise((r) => setTimeout(r, 50));
  }
  throw new Error(`${chromium} did not start (no DevToolsActivePort): ${browserErr.slice(0, 2000)}`);
}

let ws, nextId = 1;
const pending = new Map(), listeners = [];
function send(method, params = {}, sessionId) {
  const id = nextId++;
  ws.send(JSON.stringify({ id, method, params, sessionId }));
  return new Promise((ok, ko) => pending.set(id, { ok, ko, method }));
}
async function main() {
  ws = new WebSocket(await devtoolsUrl());
  await new Promise((ok, ko) => { ws.onopen = ok; ws.onerror = () => ko(new Error('DevTools WebSocket failed')); });
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.id && pending.has(m.id)) {
      const p = pending.get(m.id); pending.delete(m.id);
      if (m.error) p.ko(new Error(`${p.method}: ${m.error.message}`)); else p.ok(m.result);
    } else if (m.method) for (const l of listeners) l(m);
  };
  const version = await send('Browser.getVersion');
  console.log(`browser: ${version.product} (${version.userAgent.includes('Headless') ? 'headless' : 'headed'})`);
  for (const [pi, spec] of specs.entries()) await checkPage(pi, spec);
}

async function checkPage(pi, spec) {
  const [page, csvList] = spec.split('=');
  const csvs = csvList.split(',').map(readMotionCsv);
  const { targetId } = await send('Target.createTarget', { url: 'about:blank' });
  const { sessionId: s } = await send('Target.attachToTarget', { targetId, flatten: true });
  const problems = [];
  listeners.length = 0;
  listeners.push((m) => {
    if (m.sessionId !== s) return;
    if (m.method === 'Runtime.exceptionThrown') problems.push('exception: ' + (m.params.exceptionDetails.exception?.description || m.params.exceptionDetails.text));
    if (m.method === 'Runtime.consoleAPICalled' && (m.params.type === 'error' || m.params.type === 'assert'))
      problems.push(`console.${m.params.type}: ` + m.params.args.map((a) => a.value ?? a.description).join(' '));
    if (m.method === 'Runtime.consoleAPICalled' && m.params.type === 'warning')
      console.log(`  console.warn: ${m.params.args.map((a) => a.value ?? a.description).join(' ')}`);
    if (m.method === 'Log.entryAdded' && m.params.entry.level === 'error') problems.push(`log ${m.params.entry.source}: ${m.params.entry.text}`);
  });
  await send('Runtime.enable', {}, s);
  await send('Log.enable', {}, s);
  await send('Page.enable', {}, s);
  await send('Page.bringToFront', {}, s);  // a background target gets no animation frames
  await send('Emulation.setDeviceMetricsOverride', { width: W, height: H, deviceScaleFactor: 1, mobile: false }, s);
  const url = pathToFileURL(resolve(page)).href + '#paused';
  const tl = Date.now();
  await send('Page.navigate', { url }, s);
  const ev = async (expr) => {
    const r = await send('Runtime.evaluate', { expression: expr, returnByValue: true, awaitPromise: true }, s);
    if (r.exceptionDetails) throw new Error(`${expr}: ${r.exceptionDetails.exception?.description || r.exceptionDetails.text}`);
    return r.result.value;
  };
  let ready = null;
  for (let i = 0; i < 400 && ready !== '1'; ++i) {
    await new Promise((r) => setTimeout(r, 50));
    ready = await ev('document.body ? document.body.dataset.ready || null : null').catch(() => null);
    if (problems.length) break;
  }
  const name = basename(page);
  console.log(`${name}: ready=${ready} after ${Date.now() - tl} ms`);
  if (ready !== '1') { fail(`${name}: data-ready is ${ready}, expected "1"; ${problems.join('; ')}`); return; }
  const body = await ev('({ frames: document.body.dataset.frames, joints: document.body.dataset.joints, runs: document.body.dataset.runs, three: envmotionViewer.three })');
  console.log(`  data-frames=${body.frames} data-joints=${body.joints} runs=${body.runs} three.js r${body.three}`);
  if (Number(body.runs) !== csvs.length) fail(`${name}: ${body.runs} runs, expected ${csvs.length}`);
  if (Number(body.frames) !== csvs[0].frames) fail(`${name}: data-frames ${body.frames}, motion.csv has ${csvs[0].frames}`);
  if (Number(body.joints) !== csvs[0].names.length) fail(`${name}: data-joints ${body.joints}, motion.csv has ${csvs[0].names.length}`);
  const F = csvs[0].frames;
  const frames = [...new Set([0, 1, Math.floor(F / 3), Math.floor(F / 2), Math.floor(0.8 * F), F - 1])];
  let worst = 0, worstAt = 'every one', compared = 0;
  for (const [ri, csv] of csvs.entries()) {
    const names = await ev(`envmotionViewer.names(${ri})`);
    if (JSON.stringify(names) !== JSON.stringify(csv.names)) fail(`${name} run ${ri}: joint names ${names.join(' ')} differ from motion.csv's ${csv.names.join(' ')}`);
    for (const f of frames) {
      const got = await ev(`(() => { const v = envmotionViewer; v.setFrame(${f}); const J = v.joints(${ri}), out = [];
        for (let j = 0; j < J; ++j) out.push([v.position(${f}, j, ${ri}), v.drawnPosition(j, ${ri})]); return out; })()`);
      for (let j = 0; j < csv.names.length; ++j) {
        const want = csv.at(f, j);
        for (const [kind, p] of [['position', got[j][0]], ['drawn', got[j][1]]]) {
          const d = Math.max(...p.map((v, k) => Math.abs(v - want[k])));
          ++compared;
          if (!(d <= worst)) { worst = d; worstAt = `run ${ri} frame ${f} joint ${csv.names[j]} (${kind})`; }
        }
      }
    }
  }
  console.log(`  positions: ${compared} joint positions (position() and drawn) at frames ${frames.join(' ')}: max |difference| ${worst.toExponential(2)} m at ${worstAt}`);
  if (!(worst <= TOL)) fail(`${name}: position differs from motion.csv by ${worst} m at ${worstAt} (tolerance ${TOL} m)`);
  const shot = async (file) => {
    await ev('envmotionViewer.render()');
    const { data } = await send('Page.captureScreenshot', { format: 'png' }, s);
    const buf = Buffer.from(data, 'base64');
    if (file) writeFileSync(join(outDir, file), buf);
    return decodePng(buf);
  };
  // Overview shot of every page: a frame in the second half, all layers on.
  await ev(`envmotionViewer.setFrame(${Math.floor(0.6 * F)})`);
  await shot(`view_${name.replace(/\.html$/, '')}_${pi}.png`);
  if (pi === 0) {
    const f1 = Math.floor(0.1 * F), f2 = Math.floor(0.6 * F);
    await ev('envmotionViewer.setLayers({ truth: false, sensor: false })');
    await ev(`envmotionViewer.setFrame(${f1})`);
    const a = await shot('view_a.png');
    const box = await ev('envmotionViewer.screenBox(0)');
    await ev(`envmotionViewer.setFrame(${f2})`);
    const b = await shot('view_b.png');
    await ev(`envmotionViewer.setFrame(${f1}); envmotionViewer.setLayers({ figures: false })`);
    const c = await shot(null);
    await ev('envmotionViewer.setLayers({ figures: true, truth: true, sensor: true })');
    let bgCount = 0;  // pixels of the page's clear colour #1b2130: WebGL drew the 3D view
    for (let i = 0; i < a.w * a.h; ++i)
      if (Math.abs(a.px[4 * i] - 0x1b) <= 3 && Math.abs(a.px[4 * i + 1] - 0x21) <= 3 && Math.abs(a.px[4 * i + 2] - 0x30) <= 3) ++bgCount;
    const ab = diffPixels(a, b, null);
    const pad = 40, region = { x0: box.x0 - pad, y0: box.y0 - pad, x1: box.x1 + pad, y1: box.y1 + pad };
    const ac = diffPixels(a, c, region);
    console.log(`  screenshots ${a.w}x${a.h}: ${bgCount} background pixels; frames ${f1} vs ${f2}: ${ab.n} pixels differ; ` +
                `figure at frame ${f1}: ${ac.n} pixels, ${ac.inside} inside its screen box ` +
                `[${region.x0.toFixed(0)},${region.y0.toFixed(0)}]-[${region.x1.toFixed(0)},${region.y1.toFixed(0)}]`);
    if (bgCount < 0.01 * a.w * a.h) fail(`${name}: only ${bgCount} pixels of the clear colour #1b2130 (did WebGL render?)`);
    if (ab.n < 0.002 * a.w * a.h) fail(`${name}: screenshots at frames ${f1} and ${f2} differ in only ${ab.n} pixels`);
    if (ac.n < 300) fail(`${name}: the figure covers only ${ac.n} pixels at frame ${f1}`);
    if (ac.inside < 0.85 * ac.n) fail(`${name}: only ${ac.inside} of the figure's ${ac.n} pixels lie inside its screen box`);
    if (region.x0 < 0 || region.y0 < 0 || region.x1 > a.w || region.y1 > a.h) fail(`${name}: the figure's screen box is not inside the ${a.w}x${a.h} view`);
  }
  await new Promise((r) => setTimeout(r, 100));  // late errors from the render loop
  for (const p of problems) fail(`${name}: ${p}`);
  await send('Target.closeTarget', { targetId });
}

try {
  await main();
} catch (e) {
  fail(e.stack || String(e));
}
clearTimeout(timer);
cleanup();
console.log(`viewer_chromium: ${specs.length} page(s) in ${((Date.now() - t0) / 1000).toFixed(1)} s: ${failures.length ? failures.length + ' failure(s)' : 'all checks passed'}`);
process.exit(failures.length ? 1 : 0);
