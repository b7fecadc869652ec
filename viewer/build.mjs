// Builds the static viewer bundle: our sources plus three.js from node_modules (no bundler, no CDN).
// Usage: node build.mjs [OUT_DIR]   (default: ./bundle, which is committed so clones need no npm)
import { cpSync, mkdirSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { dirname, join } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const out = process.argv[2] ? process.argv[2] : join(here, 'bundle');
const three = join(here, 'node_modules', 'three');
const version = JSON.parse(readFileSync(join(three, 'package.json'), 'utf8')).version;

rmSync(out, { recursive: true, force: true });
mkdirSync(join(out, 'viewer', 'lib', 'addons', 'webxr'), { recursive: true });
cpSync(join(here, 'src', 'index.html'), join(out, 'index.html'));
for (const name of ['app.js', 'minimap.js', 'style.css']) {
  cpSync(join(here, 'src', name), join(out, 'viewer', name));
}
// three.module.js imports ./three.core.js, so both travel together.
for (const name of ['three.module.js', 'three.core.js']) {
  cpSync(join(three, 'build', name), join(out, 'viewer', 'lib', name));
}
cpSync(join(three, 'examples', 'jsm', 'webxr', 'VRButton.js'),
       join(out, 'viewer', 'lib', 'addons', 'webxr', 'VRButton.js'));
cpSync(join(three, 'LICENSE'), join(out, 'viewer', 'lib', 'THREE_LICENSE'));
writeFileSync(join(out, 'viewer', 'build.json'), JSON.stringify({ three: version }, null, 1) + '\n');
console.log(`viewer bundle (three ${version}) -> ${out}`);
