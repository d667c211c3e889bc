// Bundles the parts of three.js that view.html uses (entry.mjs) into dist/three-viewer.js: one
// minified classic script defining the global EnvmotionThree, so a page opened from file:// loads
// no module at all. The banner names the installed three.js version; `envmotion ... --html`
// checks it against the pinned one. Run by tools/install_deps.sh (npm ci, then npm run bundle).
// SPDX-License-Identifier: MIT
import { readFileSync } from 'node:fs';
import { build } from 'esbuild';

const three = JSON.parse(readFileSync(new URL('./node_modules/three/package.json', import.meta.url), 'utf8')).version;
const esbuild = JSON.parse(readFileSync(new URL('./node_modules/esbuild/package.json', import.meta.url), 'utf8')).version;
await build({
  entryPoints: [new URL('./entry.mjs', import.meta.url).pathname],
  outfile: new URL('./dist/three-viewer.js', import.meta.url).pathname,
  bundle: true, minify: true, format: 'iife', globalName: 'EnvmotionThree', target: 'es2020',
  legalComments: 'inline', logLevel: 'warning',
  banner: { js: `/* envmotion viewer bundle: three@${three} + OrbitControls (MIT, three.js authors), esbuild@${esbuild}; tools/viewer */` },
});
console.log(`tools/viewer/dist/three-viewer.js: three@${three}, esbuild@${esbuild}`);
