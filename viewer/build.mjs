// Builds the viewer into ONE self-contained HTML file: src/main.js and three.js bundled and
// minified by esbuild, inlined into src/index.html. The page keeps the placeholders
// <!--MOLMRA_TITLE--> and <!--MOLMRA_DATA--> that `molmra view` fills (src/view.cpp).
//   node build.mjs [OUT.html]     (default: dist/viewer.html)
import { build } from 'esbuild';
import { mkdirSync, readFileSync, renameSync, writeFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const here = dirname(fileURLToPath(import.meta.url));
const out = resolve(process.argv[2] || join(here, 'dist', 'viewer.html'));

const result = await build({
    entryPoints: [join(here, 'src', 'main.js')],
    bundle: true,
    format: 'iife',
    target: 'es2022',
    minify: true,
    legalComments: 'none',
    write: false,
    logLevel: 'warning',
});
const js = result.outputFiles[0].text;
// The script is inlined: it must not end its <script> element or open an HTML comment.
for (const bad of ['</script', '<!--', '<script'])
    if (js.toLowerCase().includes(bad)) throw new Error(`bundle contains '${bad}'`);

const template = readFileSync(join(here, 'src', 'index.html'), 'utf8');
const parts = template.split('<!--MOLMRA_SCRIPT-->');
if (parts.length !== 2) throw new Error('src/index.html must hold <!--MOLMRA_SCRIPT--> once');
const html = parts[0] + js + parts[1];
for (const p of ['<!--MOLMRA_TITLE-->', '<!--MOLMRA_DATA-->'])
    if (html.split(p).length !== 2) throw new Error(`the page must hold ${p} exactly once`);

mkdirSync(dirname(out), { recursive: true });
writeFileSync(out + '.tmp', html);
renameSync(out + '.tmp', out);
console.log(`viewer: ${out} (${(html.length / 1024).toFixed(0)} KiB)`);
