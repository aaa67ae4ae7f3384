// Drives Debian's chromium headless (playwright-core, no browser download) against a running
// fingertrack viewer: the page connects, receives N frames, the joint positions it draws equal
// the JSONL's, the canvas is not blank; saves screenshots.
// Usage: node viewer.mjs URL RESULT.jsonl N SCREENSHOT.png [MORE.png ...]
import { chromium } from 'playwright-core';
import { mkdtempSync, readFileSync, rmSync, mkdirSync, copyFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, dirname } from 'node:path';

const [url, jsonlPath, nText, ...shots] = process.argv.slice(2);
const n = Number(nText);
const executablePath = process.env.FINGERTRACK_CHROMIUM || '/usr/bin/chromium';
const fail = (msg) => { console.error('viewer test FAILED: ' + msg); process.exitCode = 1; };

const expected = readFileSync(jsonlPath, 'utf8').split('\n').filter((l) => l.length).map((l) => JSON.parse(l));
if (expected.length !== n) { fail(`the JSONL has ${expected.length} lines, expected ${n}`); process.exit(1); }

const userDataDir = mkdtempSync(join(tmpdir(), 'fingertrack-chromium-'));
const context = await chromium.launchPersistentContext(userDataDir, {
  executablePath,
  headless: true,
  viewport: { width: 1280, height: 800 },
  args: ['--no-sandbox', '--headless', '--enable-unsafe-swiftshader', '--disable-gpu', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--no-first-run'],
});
try {
  const page = context.pages()[0] || await context.newPage();
  const requests = [];
  page.on('request', (r) => requests.push(r.url()));
  const errors = [];
  page.on('pageerror', (e) => errors.push(String(e)));
  await page.goto(url);
  await page.waitForFunction(() => window.__viewer && window.__viewer.connected, null, { timeout: 30000 });
  console.log('connected');
  await page.waitForFunction((k) => window.__viewer.received >= k, n, { timeout: 60000 });
  // Let the renderer draw the last frame and the HUD catch up.
  await page.waitForFunction(() => window.__viewer.drawn > 0, null, { timeout: 10000 });
  await page.waitForTimeout(500);

  const got = await page.evaluate(() => ({ received: window.__viewer.received, frames: window.__viewer.frames }));
  if (got.received !== n) fail(`the page received ${got.received} frames, expected ${n}`);
  let joints = 0;
  const frames = got.frames.slice(-n);
  expected.forEach((e, i) => {
    const s = frames[i];
    if (!s || s.frame !== e.frame) { fail(`frame ${i}: page has ${s && s.frame}, JSONL ${e.frame}`); return; }
    e.hands.forEach((eh, h) => {
      const sh = s.hands[h];
      if (!sh || sh.name !== eh.name || sh.tracked !== eh.tracked) { fail(`frame ${e.frame} hand ${h} differs`); return; }
      for (const [finger, ef] of Object.entries(eh.fingers)) {
        const sf = sh.fingers.find((f) => f.finger === finger);
        if (!sf || sf.state !== ef.state) { fail(`frame ${e.frame} ${finger}: state ${sf && sf.state} vs ${ef.state}`); continue; }
        for (const [name, p] of Object.entries(ef.joints || {})) {
          const q = sf.joints[name];
          if (!q || q[0] !== p[0] || q[1] !== p[1] || q[2] !== p[2]) fail(`frame ${e.frame} ${finger}.${name}: page ${q} vs JSONL ${p}`);
          joints += 1;
        }
      }
    });
  });
  if (joints < n * 10) fail(`only ${joints} joints compared`);

  // Not blank: pixels away from the background colour, and some in the fingers' colours.
  const pixels = await page.evaluate(() => {
    const c = document.getElementById('scene');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let other = 0, orange = 0, blue = 0;
    for (let i = 0; i < d.length; i += 4) {
      const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
      if (Math.abs(r - 0x15) + Math.abs(g - 0x18) + Math.abs(b - 0x1d) > 60) other += 1;
      if (r > 180 && g > 80 && g < 190 && b < 110) orange += 1; // thumb
      if (b > 180 && g > 130 && r < 140) blue += 1; // index
    }
    return { other, orange, blue, total: d.length / 4 };
  });
  if (pixels.other < 2000) fail(`the canvas is nearly blank: ${JSON.stringify(pixels)}`);
  if (pixels.orange < 50 || pixels.blue < 50) fail(`thumb/index colours missing: ${JSON.stringify(pixels)}`);
  const foreign = requests.filter((r) => !r.startsWith(new URL(url).origin));
  if (foreign.length) fail(`requests outside the viewer: ${foreign.join(', ')}`);
  if (errors.length) fail(`page errors: ${errors.join('; ')}`);

  if (shots.length) {
    mkdirSync(dirname(shots[0]), { recursive: true });
    await page.screenshot({ path: shots[0] });
    for (const s of shots.slice(1)) { mkdirSync(dirname(s), { recursive: true }); copyFileSync(shots[0], s); }
  }
  console.log(`viewer test: ${got.received} frames, ${joints} joints equal to the JSONL, ${pixels.other} drawn pixels of ${pixels.total}; screenshot ${shots[0] || '(none)'}`);
} finally {
  await context.close();
  rmSync(userDataDir, { recursive: true, force: true });
}
