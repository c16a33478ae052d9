// Drives the page served from web/ in Debian's chromium: loads the sample,
// pins and drags it under ARAP, switches to LBS and to the other pin methods
// (two-step ARAP, MLS, affine, thin-plate spline), blends between two stored
// poses with the slider, removes a pin with Delete, draws and drags a bone and
// turns a pin with the wheel under LBS, checks that pins given as points are
// held exactly and that the ring turns a pin under ARAP, plays three keyframes
// and downloads their frames as a zip, uploads meshes (file input and drag and
// drop), computes weights in a background job with progress shown, checks the
// three downloads, meshes a cut-out again (pins kept, one outside the new
// outline dropped), restacks a folded bar by pin depth, checks that server
// errors reach the page, and times a drag of a 100,000-vertex cut-out.
//
// Environment: DEFORM_SERVER (the deform-server binary), DEFORM_WEB_DIR (the
// web/ folder), DEFORM_SCREENSHOT_DIR (where screenshots go; a temp folder
// by default), CHROMIUM (default /usr/bin/chromium).
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, statSync, writeFileSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import net from 'node:net';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { readZip } from './zip-read.mjs';

const here = path.dirname(fileURLToPath(import.meta.url));
const serverBinary = process.env.DEFORM_SERVER || path.resolve(here, '../../build/server/deform-server');
const webDir = process.env.DEFORM_WEB_DIR || path.resolve(here, '../../web');
const shotDir = process.env.DEFORM_SCREENSHOT_DIR || mkdtempSync(path.join(tmpdir(), 'deform-shots-'));
// The pictures the uploads use, from the repository's data/ (data/README.md).
const dataDir = path.resolve(here, '../../data');
const BACKGROUND = [247, 247, 244]; // COLORS.background in web/view.js
const MOVED = 10;                   // mesh units a dragged shape must move, at least
const DIFFERENT = 1;                // mesh units by which two methods' results must differ, at least
const SAME = 1e-6;                  // mesh units within which two poses count as equal

const tmp = mkdtempSync(path.join(tmpdir(), 'deform-web-'));
let server;
let baseUrl;
let context;
let page;
let sampleId;
let restVertices;
let sampleTriangles;
let arapVertices;
const consoleErrors = [];
const consoleWarnings = [];

// The path of data/<name>; a missing or empty file fails the test that needs it.
function dataFile(name) {
  const file = path.join(dataDir, name);
  let size = 0;
  try {
    size = statSync(file).size;
  } catch {
    assert.fail(`cannot read ${file} (the repository's data/, see data/README.md)`);
  }
  assert.ok(size > 0, `${file} is empty (see data/README.md)`);
  return file;
}

function freePort() {
  return new Promise((resolve, reject) => {
    const s = net.createServer();
    s.once('error', reject);
    s.listen(0, '127.0.0.1', () => {
      const { port } = s.address();
      s.close(() => resolve(port));
    });
  });
}

async function waitForServer(url, ms) {
  const deadline = Date.now() + ms;
  for (;;) {
    try {
      if ((await fetch(url + '/healthz')).ok) return;
    } catch {
      // not listening yet
    }
    if (Date.now() > deadline) throw new Error(`deform-server did not answer at ${url} within ${ms} ms`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

const shot = (name) => page.screenshot({ path: path.join(shotDir, `${name}.png`), fullPage: true });

/// Waits until the page has no request pending and has received a pose after `updates`.
async function settle(updates) {
  await page.waitForFunction((n) => window.deformPage.idle && window.deformPage.updates > n, updates);
}

const updates = () => page.evaluate(() => window.deformPage.updates);
const vertices = () => page.evaluate(() => window.deformPage.vertices);

/// A mesh point (mesh units) → page coordinates for the mouse.
async function pagePoint(p) {
  return page.evaluate((q) => {
    const [x, y] = window.deformPage.toScreen(q);
    const r = document.getElementById('canvas').getBoundingClientRect();
    return [r.left + x, r.top + y];
  }, p);
}

/// Number of canvas pixels that differ from the background, and a digest of all pixels.
async function canvasPixels() {
  return page.evaluate((bg) => {
    const c = document.getElementById('canvas');
    const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let painted = 0;
    let hash = 0;
    for (let i = 0; i < data.length; i += 4) {
      if (Math.abs(data[i] - bg[0]) + Math.abs(data[i + 1] - bg[1]) + Math.abs(data[i + 2] - bg[2]) > 30) painted++;
      hash = (hash * 31 + data[i] * 7 + data[i + 1] * 3 + data[i + 2]) >>> 0;
    }
    return { painted, hash };
  }, BACKGROUND);
}

/// Counts of the puffin's colours on the canvas of `on`: its black back, its
/// orange feet, and the flat fill of untextured shapes.
async function pictureColours(on = page) {
  return on.evaluate(() => {
    const c = document.getElementById('canvas');
    const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let dark = 0, orange = 0, flat = 0;
    for (let i = 0; i < data.length; i += 4) {
      const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
      if (r < 50 && g < 50 && b < 50) dark++;
      if (r > 180 && g > 60 && g < 150 && b < 80) orange++;
      if (Math.abs(r - 0x4f) + Math.abs(g - 0x7c) + Math.abs(b - 0xac) < 12) flat++;
    }
    return { dark, orange, flat };
  });
}

/// The rest vertex nearest to p.
const nearestVertex = (rest, p) => rest.reduce((best, q, i) =>
  (Math.hypot(q[0] - p[0], q[1] - p[1]) < Math.hypot(rest[best][0] - p[0], rest[best][1] - p[1]) ? i : best), 0);

/// Waits for the page's next answer to `POST …/<endpoint>` and resolves to the response.
const nextResponse = (endpoint) => page.waitForResponse((r) =>
  r.request().method() === 'POST' && new URL(r.url()).pathname.endsWith(`/${endpoint}`));

/// Picks `method` in the menu and resolves to the deform answer the page then
/// asks for (the same pins re-run), once the page has drawn it.
async function selectMethod(method) {
  const n = await updates();
  const answer = nextResponse('deform');
  await page.selectOption('#method', method);
  const body = await (await answer).json();
  await settle(n);
  assert.equal(body.method, method);
  return body;
}

/// The guidance over the canvas: what to do next, or what the last action did.
const statusText = () => page.textContent('#status');
/// The details line: the method, the server's timings, the shape's sizes.
const detailsText = () => page.textContent('#details');

/// Where a pin the server answered ({vertex, rest} or {point, rest,
/// triangle, barycentric}) is in `pose`: its vertex, or the barycentric
/// combination of its triangle's corners.
function heldIn(r, pose, triangles) {
  if (Number.isInteger(r.triangle)) {
    return [0, 1].map((k) => triangles[r.triangle].reduce((s, v, i) => s + r.barycentric[i] * pose[v][k], 0));
  }
  return pose[r.vertex];
}

/// Where the session's pins (as the server holds them) are in `pose`.
async function heldPoints(pose, id = sampleId) {
  const session = await (await fetch(`${baseUrl}/v1/shapes/${id}`)).json();
  return session.pins.map((r) => heldIn(r, pose, session.mesh.triangles));
}

function maxDistance(a, b) {
  assert.equal(a.length, b.length);
  return a.reduce((m, p, i) => Math.max(m, Math.hypot(p[0] - b[i][0], p[1] - b[i][1])), 0);
}

before(async () => {
  mkdirSync(shotDir, { recursive: true });
  const port = await freePort();
  baseUrl = `http://127.0.0.1:${port}`;
  server = spawn(serverBinary, ['--host', '127.0.0.1', '--port', String(port),
                                '--data-dir', path.join(tmp, 'data'), '--web-dir', webDir],
                 // As `scripts/deform.sh run` and the image start it: OpenMP's
                 // spinning waits would take the cores the browser draws with.
                 { stdio: ['ignore', 'ignore', 'inherit'],
                   env: { ...process.env, OMP_WAIT_POLICY: 'PASSIVE', MALLOC_ARENA_MAX: '2',
                          GLIBC_TUNABLES: 'glibc.malloc.hugetlb=1' } });
  await waitForServer(baseUrl, 15000);

  context = await chromium.launchPersistentContext(path.join(tmp, 'profile'), {
    executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
    viewport: { width: 1000, height: 900 },
  });
  page = context.pages()[0] || (await context.newPage());
  page.on('console', (m) => {
    if (m.type() === 'error') consoleErrors.push(m.text());
    if (m.type() === 'warning') consoleWarnings.push(m.text());
  });
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  console.log(`screenshots in ${shotDir}`);
});

after(async () => {
  if (context) await context.close();
  if (server && server.exitCode === null) {
    const exited = new Promise((resolve) => server.once('exit', resolve));
    server.kill('SIGTERM');
    await exited; // it may still be writing to its data folder
  }
  rmSync(tmp, { recursive: true, force: true });
});

test('the page loads with the sample drawn and no console errors', async () => {
  await page.goto(baseUrl + '/');
  await page.waitForFunction(() => window.deformPage && window.deformPage.shapeId && window.deformPage.idle);
  const shapes = (await (await fetch(baseUrl + '/v1/shapes')).json()).shapes;
  sampleId = shapes.find((s) => s.name === 'sample-bar').id;
  assert.equal(await page.evaluate(() => window.deformPage.shapeId), sampleId);
  assert.equal(await page.inputValue('#shape'), sampleId);
  restVertices = await vertices();
  sampleTriangles = (await (await fetch(`${baseUrl}/v1/shapes/${sampleId}`)).json()).mesh.triangles;
  const { painted } = await canvasPixels();
  assert.ok(painted > 1000, `the canvas shows the sample (${painted} painted pixels)`);
  await shot('01-sample');
  assert.deepEqual(consoleErrors, []);
});

/// The canvas's box in the window, and the window's size and scroll size.
const layout = () => page.evaluate(() => {
  const r = document.getElementById('canvas').getBoundingClientRect();
  return { left: r.left, top: r.top, right: r.right, bottom: r.bottom, width: r.width, height: r.height,
           innerWidth: window.innerWidth, innerHeight: window.innerHeight,
           scrollWidth: document.documentElement.scrollWidth, scrollHeight: document.documentElement.scrollHeight };
});

function assertCanvasInWindow(box, label) {
  assert.ok(box.left >= 0 && box.top >= 0 && box.right <= box.innerWidth && box.bottom <= box.innerHeight,
            `${label}: the canvas ${JSON.stringify(box)} is wholly inside the window`);
  assert.ok(box.width >= 0.6 * box.innerWidth, `${label}: the canvas takes most of the width (${box.width} px)`);
  assert.ok(box.height >= 0.5 * box.innerHeight, `${label}: and most of the height (${box.height} px)`);
  assert.ok(box.scrollWidth <= box.innerWidth && box.scrollHeight <= box.innerHeight, `${label}: nothing scrolls`);
}

test('the canvas fills a laptop window and a phone, and keeps its size when the method changes', async () => {
  for (const [width, height, name] of [[1280, 800, 'laptop'], [390, 844, 'phone']]) {
    await page.setViewportSize({ width, height });
    await page.waitForTimeout(150); // the canvas observes its new size and redraws
    const box = await layout();
    assertCanvasInWindow(box, name);
    const painted = (await canvasPixels()).painted;
    assert.ok(painted > 1000, `${name}: the sample is drawn (${painted} painted pixels)`);
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    await shot(`30-layout-${name}-${width}x${height}`);

    // LBS shows its weights' controls in the side panel, not over the canvas.
    await page.selectOption('#method', 'lbs');
    await page.waitForFunction(() => !document.getElementById('weights-panel').hidden);
    const lbs = await layout();
    assert.deepEqual([lbs.left, lbs.top, lbs.width, lbs.height], [box.left, box.top, box.width, box.height],
                     `${name}: the canvas keeps its place and size under LBS`);
    await page.selectOption('#method', 'arap');
    await page.waitForFunction(() => window.deformPage.idle);
  }
  // On the phone the panel is a drawer, closed until asked for.
  assert.equal(await page.isVisible('#panel'), false, 'the phone starts with the panel closed');
  await page.click('#panel-toggle');
  assert.equal(await page.isVisible('#panel'), true, 'the Panel button opens it');
  assert.equal(await page.getAttribute('#panel-toggle', 'aria-expanded'), 'true');
  const open = await layout();
  assert.ok(open.left >= 0 && open.top >= 0 && open.right <= open.innerWidth && open.bottom <= open.innerHeight &&
            open.height >= 0.35 * open.innerHeight, `the canvas stays whole beside the open panel (${JSON.stringify(open)})`);
  const panel = await page.evaluate(() => document.getElementById('panel').getBoundingClientRect().toJSON());
  assert.ok(panel.top >= open.bottom - 0.5, 'the panel is below the canvas, not over it');
  assert.ok((await canvasPixels()).painted > 1000, 'the shape is drawn in the smaller canvas');
  await shot('31-layout-phone-panel-open');
  await page.click('#panel-toggle');
  assert.equal(await page.isVisible('#panel'), false);
  await page.setViewportSize({ width: 1000, height: 900 });
  await page.waitForTimeout(150);
  assert.equal(await page.isVisible('#panel'), true, 'beside the canvas on a wider window');
});

test('? opens the help with every key, and Escape closes it', async () => {
  await page.focus('#canvas');
  await page.keyboard.press('?');
  const help = page.locator('#help');
  await help.waitFor({ state: 'visible' });
  const text = await help.textContent();
  for (const key of ['Alt+wheel', 'Space+drag', 'F, Fit', 'Shift+drag', 'Delete', 'Ctrl+Z', 'N', 'Escape', '?']) {
    assert.ok(text.includes(key), `the help lists ${key}`);
  }
  await shot('32-help');
  await page.keyboard.press('Escape');
  await help.waitFor({ state: 'hidden' });
  await page.click('#help-button');
  await help.waitFor({ state: 'visible' });
  await page.click('#help-close');
  await help.waitFor({ state: 'hidden' });
});

test('two pins and a drag deform the sample under ARAP', async () => {
  const before = await canvasPixels();
  assert.match(await statusText(), /^Click the shape to pin it/);
  // Above the bar: no pin, and the page says why.
  await page.mouse.click(...(await pagePoint([400, 150])));
  assert.equal(await statusText(), "That's outside the shape: click on it.");
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, 0);
  await shot('02-outside-the-shape');
  let n = await updates();
  const put = page.waitForRequest((r) => r.method() === 'PUT' && r.url().endsWith('/pins'));
  await page.mouse.click(...(await pagePoint([210, 300])));
  const sentPins = (await put).postDataJSON().pins;
  assert.deepEqual(sentPins.map((p) => Object.keys(p)), [['point']], 'the pin is sent as a point');
  assert.ok(maxDistance([sentPins[0].point], [[210, 300]]) < 1, `the point clicked (${sentPins[0].point})`);
  await settle(n);
  assert.match(await statusText(), /^Drag the pin to move the shape; add a second pin/);
  n = await updates();
  await page.mouse.click(...(await pagePoint([590, 300])));
  await settle(n);
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, 2);
  assert.match(await statusText(), /^Two pins turn the shape; add a third to bend it/);
  await shot('02-two-pins');

  n = await updates();
  await page.mouse.move(...(await pagePoint([590, 300])));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([590, 180])), { steps: 20 });
  await page.mouse.up();
  await settle(n);
  arapVertices = await vertices();
  assert.ok(maxDistance(arapVertices, restVertices) > MOVED, 'the drag moved the vertices');

  // The page shows the session's pose as the server stores it.
  const session = await (await fetch(`${baseUrl}/v1/shapes/${sampleId}`)).json();
  assert.ok(maxDistance(session.pose, arapVertices) < 1e-9, 'the page shows the server pose');
  const after = await canvasPixels();
  assert.notEqual(after.hash, before.hash, 'the drawn pixels changed');
  assert.match(await detailsText(), /server [0-9.]+ ms · round trip [0-9.]+ ms/);
  await shot('03-arap-drag');
});

test('a shape opened in another tab shows its session\'s pins and pose', async () => {
  const session = await (await fetch(`${baseUrl}/v1/shapes/${sampleId}`)).json();
  assert.equal(session.pins.length, 2);
  const tab = await context.newPage();
  try {
    await tab.setViewportSize({ width: 1000, height: 900 });
    await tab.goto(`${baseUrl}/?reopen#shape=${sampleId}`);
    await tab.waitForFunction((id) => window.deformPage && window.deformPage.shapeId === id, sampleId);
    const shown = await tab.evaluate(() => ({ pins: window.deformPage.pins, vertices: window.deformPage.vertices }));
    assert.ok(maxDistance(shown.vertices, session.pose) < SAME, 'the session\'s pose, not the rest shape');
    assert.ok(maxDistance(shown.vertices, restVertices) > MOVED);
    assert.deepEqual(shown.pins.map((p) => p.point), session.pins.map((p) => p.point || p.rest), 'its pins');
    shown.pins.forEach((p, i) => {
      const held = heldIn(session.pins[i], session.pose, session.mesh.triangles);
      assert.ok(maxDistance([p.target], [held]) < SAME, `pin ${i} is drawn where its point is on the pose`);
    });
    const mine = await page.evaluate(() => window.deformPage.pins);
    assert.ok(maxDistance(shown.pins.map((p) => p.target), mine.map((p) => p.target)) < 1e-6,
              'where this tab has them');
    await tab.screenshot({ path: path.join(shotDir, '03-reopened.png') });
  } finally {
    await tab.close();
  }
});

/// The canvas's size in CSS pixels, and the screen box of the pose.
const poseOnCanvas = () => page.evaluate(() => {
  const r = document.getElementById('canvas').getBoundingClientRect();
  const s = window.deformPage.vertices.map((p) => window.deformPage.toScreen(p));
  return { width: r.width, height: r.height,
           min: [Math.min(...s.map((p) => p[0])), Math.min(...s.map((p) => p[1]))],
           max: [Math.max(...s.map((p) => p[0])), Math.max(...s.map((p) => p[1]))] };
});
const inside = (b) => b.min[0] >= 0 && b.min[1] >= 0 && b.max[0] <= b.width && b.max[1] <= b.height;

test('the wheel zooms about the pointer, the middle button and Space+drag pan, and Fit brings the shape back', async () => {
  const toWorld = (s) => page.evaluate((q) => window.deformPage.toWorld(q), s);
  const toScreen = (w) => page.evaluate((q) => window.deformPage.toScreen(q), w);
  const box = await page.evaluate(() => document.getElementById('canvas').getBoundingClientRect().toJSON());
  const pinsBefore = await page.evaluate(() => window.deformPage.pins);
  const u = await updates();

  // Zoom in about a point that is not the centre: the mesh point under the pointer stays there.
  const s = [Math.round(box.width * 0.3), Math.round(box.height * 0.6)];
  const PIXEL = 1; // CSS pixels: the pointer's position reaches the page rounded
  const under = await toWorld(s);
  const scale = await page.evaluate(() => window.deformPage.scale);
  await page.mouse.move(box.left + s[0], box.top + s[1]);
  await page.mouse.wheel(0, -300);
  await page.waitForFunction((k) => window.deformPage.scale > k, scale);
  const zoomed = await page.evaluate(() => window.deformPage.scale);
  assert.ok(zoomed > 1.5 * scale, `the wheel up zoomed in (${scale.toFixed(3)} → ${zoomed.toFixed(3)})`);
  const stays = await toScreen(under);
  assert.ok(Math.hypot(stays[0] - s[0], stays[1] - s[1]) < PIXEL, `the point under the pointer stays (${stays})`);
  await shot('33-zoomed');

  // The middle button pans; so does Space+drag. Neither touches the pins.
  await page.mouse.down({ button: 'middle' });
  await page.mouse.move(box.left + s[0] + 80, box.top + s[1] + 40, { steps: 4 });
  await page.mouse.up({ button: 'middle' });
  let moved = await toScreen(under);
  assert.ok(Math.hypot(moved[0] - s[0] - 80, moved[1] - s[1] - 40) < PIXEL, `the middle button panned (${moved})`);
  await page.focus('#canvas');
  await page.keyboard.down('Space');
  await page.mouse.down();
  await page.mouse.move(box.left + s[0] + 30, box.top + s[1] + 40, { steps: 4 });
  await page.mouse.up();
  await page.keyboard.up('Space');
  moved = await toScreen(under);
  assert.ok(Math.hypot(moved[0] - s[0] - 30, moved[1] - s[1] - 40) < PIXEL, `Space+drag panned (${moved})`);
  assert.deepEqual(await page.evaluate(() => window.deformPage.pins), pinsBefore, 'no pin added or moved');
  assert.equal(await updates(), u, 'and nothing sent');

  // Two fingers: spread apart, they zoom about their midpoint, which moves with them.
  const finger = (type, pointerId, x, y) => page.evaluate(({ type, pointerId, x, y }) => {
    document.getElementById('canvas').dispatchEvent(new PointerEvent(type, {
      pointerId, pointerType: 'touch', isPrimary: pointerId === 1, clientX: x, clientY: y,
      button: type === 'pointermove' ? -1 : 0, buttons: type === 'pointerup' ? 0 : 1, bubbles: true, cancelable: true,
    }));
  }, { type, pointerId, x, y });
  const [ax, ay] = [box.left + 40, box.top + 60]; // above the bar, on no pin
  const mid0 = [ax + 50 - box.left, ay - box.top];
  const pinchedAt = await toWorld(mid0);
  const beforePinch = await page.evaluate(() => window.deformPage.scale);
  await finger('pointerdown', 1, ax, ay);
  await finger('pointerdown', 2, ax + 100, ay);
  await finger('pointermove', 2, ax + 200, ay + 20); // the fingers twice as far apart, nearly
  const spread = Math.hypot(200, 20) / 100;
  await finger('pointerup', 2, ax + 200, ay + 20);
  await finger('pointerup', 1, ax, ay);
  const pinched = await page.evaluate(() => window.deformPage.scale);
  assert.ok(Math.abs(pinched / beforePinch - spread) < 1e-6, `the pinch zoomed by the spread (${pinched / beforePinch})`);
  const follows = await toScreen(pinchedAt);
  const mid1 = [ax + 100 - box.left, ay + 10 - box.top];
  assert.ok(Math.hypot(follows[0] - mid1[0], follows[1] - mid1[1]) < 1e-6, `the point under the fingers followed them`);
  assert.deepEqual(await page.evaluate(() => window.deformPage.pins), pinsBefore, 'the fingers added no pin');

  // F fits the view to the shape again.
  await page.keyboard.press('f');
  const fit = await page.evaluate(() => window.deformPage.scale);
  assert.ok(fit < zoomed && Math.abs(fit / scale - 1) < 0.5, `F fits again (scale ${fit.toFixed(3)})`);
  assert.ok(inside(await poseOnCanvas()), 'the shape is in view');

  // A drag that takes part of the shape off the canvas: the view stays put
  // (it does not slide under the pointer), the hint says so, Fit brings it back.
  const end = (await page.evaluate(() => window.deformPage.pins))[1].target;
  const from = await pagePoint(end);
  let n = await updates();
  await page.mouse.move(...from);
  await page.mouse.down();
  await page.mouse.move(from[0] - 100, box.top + box.height - 2, { steps: 20 });
  await page.mouse.up();
  await settle(n);
  const off = await poseOnCanvas();
  assert.ok(!inside(off), `part of the shape is off the canvas (${JSON.stringify(off)})`);
  assert.match(await statusText(), /off the view: F fits it/);
  await page.mouse.move(10, 10);
  await shot('34-dragged-off');
  await page.click('#fit');
  const fitted = await poseOnCanvas();
  assert.ok(inside(fitted), `Fit brought the whole shape into view (${JSON.stringify(fitted)})`);
  await shot('35-fitted');

  // Undo the drag, and fit the view to the shape as the tests after this one expect.
  n = await updates();
  await page.click('#undo');
  await settle(n);
  await page.click('#fit');
  const again = await page.evaluate(() => window.deformPage.scale);
  assert.ok(Math.abs(again / fit - 1) < 0.01, `the same fit as before the drag (${again.toFixed(3)})`);
});

test('switching the method to LBS re-runs the drag with a different result', async () => {
  const n = await updates();
  await page.selectOption('#method', 'lbs');
  await settle(n);
  const lbs = await vertices();
  assert.ok(maxDistance(lbs, restVertices) > MOVED, 'LBS also deforms');
  assert.ok(maxDistance(lbs, arapVertices) > 1, 'LBS differs from ARAP');
  assert.match(await detailsText(), /^LBS/);

  await page.click('#weights-show');
  await page.waitForFunction(() => {
    const img = document.getElementById('weights-img');
    return !img.hidden && img.complete && img.naturalWidth > 0;
  });
  await shot('04-lbs-weights');
});

test('undo brings back the pins before the drag', async () => {
  const n = await updates();
  await page.focus('#canvas');
  await page.keyboard.press('Control+z');
  await settle(n);
  assert.ok(maxDistance(await vertices(), restVertices) < 1e-6, 'LBS with resting handles is the rest shape');
  const m = await updates();
  await page.click('#redo');
  await settle(m);
  assert.ok(maxDistance(await vertices(), restVertices) > MOVED, 'redo drags again');
});

test('each pin method re-runs the same drag and shows the server\'s solve time', async () => {
  // Back to ARAP, and a third pin off the line through the first two, so that
  // the methods that need three pins not on a line have them; dragged down,
  // so that the pins ask for more than a rigid motion.
  let n = await updates();
  await page.selectOption('#method', 'arap');
  await settle(n);
  const low = nearestVertex(restVertices, [400, 340]);
  const from = await pagePoint((await vertices())[low]);
  n = await updates();
  await page.mouse.click(...from);
  await settle(n);
  n = await updates();
  await page.mouse.move(...from);
  await page.mouse.down();
  await page.mouse.move(from[0], from[1] + 100, { steps: 10 });
  await page.mouse.up();
  await settle(n);
  const pins = await page.evaluate(() => window.deformPage.pins);
  assert.equal(pins.length, 3);
  assert.ok(maxDistance([pins[2].point], [restVertices[low]]) < 1, 'the third pin is on the point clicked');
  const arap = await vertices();
  const results = {};
  await shot('10-method-arap-three-pins');

  for (const id of ['arap-two-step', 'mls-rigid', 'mls-similarity', 'mls-affine', 'affine', 'tps']) {
    const body = await selectMethod(id);
    const drawn = await vertices();
    assert.ok(maxDistance(drawn, body.vertices) < 1e-9, `${id}: the page draws the server's answer`);
    assert.ok(maxDistance(drawn, restVertices) > MOVED, `${id} deforms`);
    const d = maxDistance(drawn, arap);
    assert.ok(d > DIFFERENT, `${id} differs from ARAP (by ${d.toFixed(2)})`);
    const held = await heldPoints(drawn);
    pins.forEach((pin, i) => {
      assert.ok(maxDistance([held[i]], [pin.target]) < 1e-6, `${id} puts pin ${i}'s point on its target`);
    });
    const status = await detailsText();
    const shown = status.match(/solve ([0-9.]+) ms/);
    assert.ok(shown && Math.abs(Number(shown[1]) - body.timing_ms.solve) <= 0.005,
              `the details "${status}" show the server's solve time ${body.timing_ms.solve} ms`);
    assert.match(status, /server [0-9.]+ ms · round trip [0-9.]+ ms/);
    results[id] = drawn;
    await shot(`10-method-${id}`);
  }
  // Three pins fix an affine map, which is then all a thin-plate spline can do.
  assert.ok(maxDistance(results.tps, results.affine) < SAME, 'with three pins the spline is the affine map');
  assert.ok(maxDistance(results['mls-rigid'], results.affine) > DIFFERENT, 'MLS rigid is not affine');
});

test('a method that needs more pins than there are shows the server\'s message', async () => {
  // Down to two pins under ARAP, then MLS affine, which needs three.
  let n = await updates();
  await page.selectOption('#method', 'arap');
  await settle(n);
  const third = (await page.evaluate(() => window.deformPage.pins))[2].target;
  n = await updates();
  await page.mouse.click(...(await pagePoint(third)), { button: 'right' });
  await settle(n);
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, 2);

  const logged = consoleErrors.length;
  const answer = nextResponse('deform');
  await page.selectOption('#method', 'mls-affine');
  const response = await answer;
  assert.equal(response.status(), 422);
  const { error } = await response.json();
  const alert = page.locator('#error');
  await alert.waitFor({ state: 'visible' });
  assert.ok((await alert.textContent()).includes(error.message),
            `the alert carries the server's message "${error.message}"`);
  await page.waitForFunction(() => window.deformPage.idle);
  await shot('11-mls-affine-two-pins');
  // The browser logs the failed request itself; nothing else may be logged.
  assert.deepEqual(consoleErrors.slice(logged).filter((t) => !/status of 422/.test(t)), []);

  // A method that manages with two pins takes the message down.
  n = await updates();
  await page.selectOption('#method', 'mls-rigid');
  await settle(n);
  assert.equal(await alert.isVisible(), false);
});

test('the slider blends stored poses A and B, under ARAP and linearly', async () => {
  const logged = consoleErrors.length;
  const slider = page.locator('#blend-t');
  assert.ok(await slider.isDisabled(), 'no blending before two poses are stored');

  // Pose A: the rest shape (pins back at rest, under ARAP).
  let n = await updates();
  await page.selectOption('#method', 'arap');
  await settle(n);
  n = await updates();
  await page.click('#reset');
  await settle(n);
  const poseA = await vertices();
  await page.click('#store-a');
  await page.waitForFunction(() => /Pose A stored/.test(document.getElementById('status').textContent));
  assert.ok(await slider.isDisabled(), 'still no blending with pose A alone');
  await shot('12-pose-a');

  // Pose B: a bigger drag, the free end swung up and over; stored from the keyboard.
  const end = (await page.evaluate(() => window.deformPage.pins))[1].target;
  n = await updates();
  await page.mouse.move(...(await pagePoint(end)));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([360, 130])), { steps: 20 });
  await page.mouse.up();
  await settle(n);
  const poseB = await vertices();
  assert.ok(maxDistance(poseB, poseA) > 10 * MOVED, 'pose B is a big drag');
  await page.focus('#store-b');
  await page.keyboard.press('Enter');
  await page.waitForFunction(() => !document.getElementById('blend-t').disabled);
  await shot('13-pose-b');

  // The server holds what the page showed.
  const stored = async (name) =>
    (await (await fetch(`${baseUrl}/v1/shapes/${sampleId}/poses/${name}`)).json()).vertices;
  assert.ok(maxDistance(await stored('A'), poseA) < SAME, 'pose A is stored as drawn');
  assert.ok(maxDistance(await stored('B'), poseB) < SAME, 'pose B is stored as drawn');

  const answers = []; // the page's interpolation responses, in the order they came
  const collect = (r) => { if (new URL(r.url()).pathname.endsWith('/interpolate')) answers.push(r); };
  page.on('response', collect);
  const halfway = {};
  for (const method of ['arap', 'linear']) {
    await page.selectOption('#blend-method', method);
    await slider.focus();
    n = await updates();
    await page.keyboard.press('End');
    await settle(n);
    assert.equal(await page.evaluate(() => window.deformPage.mode), 'blend');
    assert.ok(maxDistance(await vertices(), poseB) < SAME, `${method}: t = 1 is pose B`);
    n = await updates();
    await page.keyboard.press('Home');
    await settle(n);
    assert.ok(maxDistance(await vertices(), poseA) < SAME, `${method}: t = 0 is pose A`);

    // Fifty key presses in a row: the page keeps one request in flight and
    // ends on the newest value.
    const sent = answers.length;
    n = await updates();
    for (let k = 0; k < 50; k++) await page.keyboard.press('ArrowRight');
    await settle(n);
    assert.equal(await slider.inputValue(), '0.5');
    assert.ok(answers.length - sent <= 50, `at most one request per key press (${answers.length - sent})`);
    const last = await answers[answers.length - 1].json();
    assert.deepEqual(last.frames.map((f) => f.t), [0.5], 'the last request asked for the newest t');
    halfway[method] = await vertices();
    const expected = await (await fetch(`${baseUrl}/v1/shapes/${sampleId}/interpolate`, {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ from: { pose: 'A' }, to: { pose: 'B' }, t: 0.5, method }),
    })).json();
    assert.ok(maxDistance(halfway[method], expected.frames[0].vertices) < SAME, `${method}: t = 0.5 is drawn`);
    const status = await detailsText();
    const perFrame = status.match(/t = 0\.50: per frame ([0-9.]+) ms/);
    assert.ok(perFrame && Math.abs(Number(perFrame[1]) - last.timing_ms.per_frame) <= 0.005,
              `the details "${status}" show the server's time per frame ${last.timing_ms.per_frame} ms`);
    assert.match(status, /round trip [0-9.]+ ms/);
    await shot(`14-blend-${method}-half`);
  }
  page.off('response', collect);
  assert.match(await detailsText(), /^Linear blend/);
  const mid = poseA.map((p, i) => [(p[0] + poseB[i][0]) / 2, (p[1] + poseB[i][1]) / 2]);
  assert.ok(maxDistance(halfway.linear, mid) < SAME, 'the linear blend at t = 0.5 is the mean of A and B');
  const d = maxDistance(halfway.arap, halfway.linear);
  assert.ok(d > DIFFERENT, `ARAP interpolation differs from the linear blend (by ${d.toFixed(2)})`);

  // Moving a pin goes back to the pins' pose: the server's answer, with every
  // pin on its target (ARAP holds them exactly).
  n = await updates();
  const answer = nextResponse('deform');
  await page.focus('#canvas');
  await page.keyboard.press('ArrowUp');
  const body = await (await answer).json();
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.mode), 'drag');
  const drawn = await vertices();
  assert.ok(maxDistance(drawn, body.vertices) < 1e-9, 'the page draws the deform answer again');
  const held = await heldPoints(drawn);
  (await page.evaluate(() => window.deformPage.pins)).forEach((pin, i) => {
    assert.ok(maxDistance([held[i]], [pin.target]) < SAME, `pin ${i} holds its target`);
  });
  assert.match(await detailsText(), /^ARAP: /);
  assert.deepEqual(consoleErrors.slice(logged), []);
});

test('Delete removes the selected pin, and undo brings it back', async () => {
  await page.focus('#canvas');
  let pins = await page.evaluate(() => window.deformPage.pins);
  assert.equal(pins.length, 2);
  // N walks the grips from the one selected; the first pin is the one kept.
  for (let k = 0; k < 3; k++) {
    const selected = await page.evaluate(() => window.deformPage.selected);
    if (selected && selected.kind === 'pin' && selected.index === 1) break;
    await page.keyboard.press('n');
  }
  assert.deepEqual(await page.evaluate(() => window.deformPage.selected), { kind: 'pin', index: 1 });
  let n = await updates();
  await page.keyboard.press('Delete');
  await settle(n);
  const left = await page.evaluate(() => window.deformPage.pins);
  assert.deepEqual(left.map((p) => p.point), [pins[0].point], 'the selected pin went, the other stayed');
  assert.equal(await page.evaluate(() => window.deformPage.selected), null);
  await shot('15-pin-deleted');

  n = await updates();
  await page.keyboard.press('Control+z');
  await settle(n);
  assert.deepEqual(await page.evaluate(() => window.deformPage.pins), pins, 'undo brings the pin back');
  // ARAP starts from the pose on screen, so the pose is not quite the one
  // before the Delete; it holds the pins again, though.
  const held = await heldPoints(await vertices());
  pins.forEach((pin, i) => {
    assert.ok(maxDistance([held[i]], [pin.target]) < SAME, `pin ${i} holds its target again`);
  });
});

/// The rigid motion that carries a bone's rest segment onto its ends (no stretch).
function boneMotion(bone) {
  const angle = Math.atan2(bone.to[1] - bone.from[1], bone.to[0] - bone.from[0]) -
                Math.atan2(bone.restTo[1] - bone.restFrom[1], bone.restTo[0] - bone.restFrom[0]);
  const [c, s] = [Math.cos(angle), Math.sin(angle)];
  return (p) => {
    const d = [p[0] - bone.restFrom[0], p[1] - bone.restFrom[1]];
    return [bone.from[0] + c * d[0] - s * d[1], bone.from[1] + s * d[0] + c * d[1]];
  };
}

/// Waits for the page's next answer to `PUT …/handles`.
const nextHandles = () => page.waitForResponse((r) =>
  r.request().method() === 'PUT' && new URL(r.url()).pathname.endsWith('/handles'));

/// Draws a bone from `from` to `to` (mesh units) with Shift+drag, in `steps` moves.
async function drawBone(from, to, steps = 10) {
  await page.keyboard.down('Shift');
  await page.mouse.move(...(await pagePoint(from)));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint(to)), { steps });
  await page.mouse.up();
  await page.keyboard.up('Shift');
}

let boneVertices; // the vertices the server ties to the bone

test('a bone drawn with Shift under LBS bends the shape, the mesh following its tip', async () => {
  let n = await updates();
  await page.selectOption('#method', 'lbs');
  await settle(n);
  n = await updates();
  await page.click('#reset');
  await settle(n);
  assert.ok(maxDistance(await vertices(), restVertices) < SAME, 'LBS with the pins at rest is the rest shape');
  const pinsBefore = await page.evaluate(() => window.deformPage.pins);

  // Shift+drag along the middle of the bar draws a bone from root to tip.
  n = await updates();
  const handles = nextHandles();
  await drawBone([330, 300], [470, 300]);
  const response = await handles;
  await settle(n);
  assert.equal(response.status(), 200);
  const sentHandles = response.request().postDataJSON().handles;
  assert.deepEqual(sentHandles.map((h) => h.type), ['point', 'point', 'bone'], 'pins first, then the bone');
  let bone = (await page.evaluate(() => window.deformPage.bones))[0];
  assert.equal((await page.evaluate(() => window.deformPage.bones)).length, 1);
  assert.deepEqual([sentHandles[2].from, sentHandles[2].to], [bone.restFrom, bone.restTo], 'the bone is sent at rest');
  assert.ok(Math.hypot(bone.restFrom[0] - 330, bone.restFrom[1] - 300) < 2, 'the root is where the drag began');
  assert.ok(Math.hypot(bone.restTo[0] - 470, bone.restTo[1] - 300) < 2, 'the tip is where it ended');
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, pinsBefore.length, 'no pin was added');
  assert.ok(maxDistance(await vertices(), restVertices) < SAME, 'a bone at rest leaves the rest shape');
  boneVertices = (await response.json()).handles[2].vertices;
  assert.ok(boneVertices.length >= 2, `the server ties vertices to the bone (${boneVertices.length})`);
  await page.mouse.move(10, 10); // the pointer off the canvas, for the picture
  await shot('16-bone-drawn');

  // Dragging the tip swings the bone about its root: the tip keeps the
  // bone's length and points where the pointer went.
  n = await updates();
  await page.mouse.move(...(await pagePoint(bone.to)));
  await page.mouse.down();
  const aim = [440, 200];
  await page.mouse.move(...(await pagePoint(aim)), { steps: 10 });
  await page.mouse.up();
  await settle(n);
  bone = (await page.evaluate(() => window.deformPage.bones))[0];
  const length = Math.hypot(bone.restTo[0] - bone.restFrom[0], bone.restTo[1] - bone.restFrom[1]);
  assert.ok(Math.abs(Math.hypot(bone.to[0] - bone.from[0], bone.to[1] - bone.from[1]) - length) < 1e-6,
            'a bone that does not stretch keeps its length');
  assert.ok(maxDistance([bone.from], [bone.restFrom]) < SAME, 'the root stayed');
  const pointing = Math.atan2(aim[1] - bone.from[1], aim[0] - bone.from[0]);
  const angle = Math.atan2(bone.to[1] - bone.from[1], bone.to[0] - bone.from[0]);
  assert.ok(Math.abs(angle - pointing) < 0.02, 'the tip points where the pointer went');
  const posed = await vertices();
  assert.ok(maxDistance(posed, restVertices) > MOVED, 'the bone bent the bar');
  const motion = boneMotion(bone);
  for (const v of boneVertices) {
    const want = motion(restVertices[v]);
    assert.ok(Math.hypot(posed[v][0] - want[0], posed[v][1] - want[1]) < 1e-6,
              `vertex ${v}, on the bone, moves with it`);
  }
  const tipVertex = boneVertices.reduce((best, v) =>
    (Math.hypot(restVertices[v][0] - bone.restTo[0], restVertices[v][1] - bone.restTo[1]) <
     Math.hypot(restVertices[best][0] - bone.restTo[0], restVertices[best][1] - bone.restTo[1]) ? v : best));
  const gap = Math.hypot(posed[tipVertex][0] - bone.to[0], posed[tipVertex][1] - bone.to[1]);
  const restGap = Math.hypot(restVertices[tipVertex][0] - bone.restTo[0], restVertices[tipVertex][1] - bone.restTo[1]);
  assert.ok(Math.abs(gap - restGap) < 1e-6, `the mesh at the tip follows the tip (${gap.toFixed(2)} units off)`);
  await page.mouse.move(10, 10);
  await shot('17-bone-dragged');

  // Undo takes back the drag, then the bone; redo brings both again.
  await page.focus('#canvas');
  n = await updates();
  await page.keyboard.press('Control+z');
  await settle(n);
  assert.ok(maxDistance(await vertices(), restVertices) < SAME, 'undo: the bone at rest');
  n = await updates();
  await page.keyboard.press('Control+z');
  await settle(n);
  assert.equal((await page.evaluate(() => window.deformPage.bones)).length, 0, 'undo again: no bone');
  for (let k = 0; k < 2; k++) {
    n = await updates();
    await page.click('#redo');
    await settle(n);
  }
  assert.ok(maxDistance(await vertices(), posed) < SAME, 'redo twice: the bone bent again');

  // The bone's weights: 1 along it, fading away from it.
  await page.selectOption('#weights-handle', { label: 'Bone 1' });
  await page.click('#weights-show');
  await page.waitForFunction(() => {
    const img = document.getElementById('weights-img');
    return !img.hidden && img.complete && img.naturalWidth > 0;
  });
  await shot('18-bone-weights');

  // A bone that may stretch takes its tip where the pointer goes; made
  // rigid again, it goes back to its length.
  await page.check('#bone-stretch');
  const sent = []; // the page's deform requests
  const collect = (r) => { if (r.method() === 'POST' && r.url().endsWith('/deform')) sent.push(r.postDataJSON()); };
  page.on('request', collect);
  n = await updates();
  const far = [bone.to[0] + 40, bone.to[1] - 40];
  await page.mouse.move(...(await pagePoint(bone.to)));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint(far)), { steps: 5 });
  await page.mouse.up();
  await settle(n);
  let transform = sent[sent.length - 1].transforms[2];
  let stretched = (await page.evaluate(() => window.deformPage.bones))[0];
  assert.ok(Math.hypot(stretched.to[0] - far[0], stretched.to[1] - far[1]) < 2, 'the tip went to the pointer');
  assert.deepEqual(transform, { from: stretched.from, to: stretched.to, stretch: true });
  const longer = await vertices();
  assert.ok(maxDistance(longer, posed) > MOVED, 'the stretched bone pulls the bar further');
  n = await updates();
  await page.uncheck('#bone-stretch');
  await settle(n);
  page.off('request', collect);
  transform = sent[sent.length - 1].transforms[2];
  stretched = (await page.evaluate(() => window.deformPage.bones))[0];
  assert.ok(Math.abs(Math.hypot(stretched.to[0] - stretched.from[0], stretched.to[1] - stretched.from[1]) - length) < 1e-6,
            'rigid again, the bone has its rest length');
  assert.equal(transform.stretch, false);
  // Back to the bent pose, for the tests that follow.
  for (let k = 0; k < 2; k++) {
    n = await updates();
    await page.click('#undo');
    await settle(n);
  }
  assert.ok(maxDistance(await vertices(), posed) < SAME, 'two undos: the bent pose again');
});

test('a bone drawn outside the shape is refused on the page', async () => {
  const before = await page.evaluate(() => window.deformPage.bones.length);
  await page.click('#draw-bone');
  assert.equal(await page.getAttribute('#draw-bone', 'aria-pressed'), 'true');
  // From the bar up into the empty canvas above it.
  await page.mouse.move(...(await pagePoint([300, 330])));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([300, 150])), { steps: 5 });
  await page.mouse.up();
  assert.match(await statusText(), /inside the shape/);
  assert.equal(await page.evaluate(() => window.deformPage.bones.length), before);
  assert.equal(await page.getAttribute('#draw-bone', 'aria-pressed'), 'false', 'the toggle is for one bone');
});

test('a bone the server refuses is taken off again, with the server\'s message', async () => {
  const logged = consoleErrors.length;
  const bones = await page.evaluate(() => window.deformPage.bones);
  const before = await vertices();
  // From the bar's middle onto the first pin: the server will not let a bone
  // and a pin hold the same vertex.
  const handles = nextHandles();
  await drawBone([260, 300], [205, 300], 5);
  const response = await handles;
  assert.equal(response.status(), 422);
  const { error } = await response.json();
  assert.match(error.field, /^\/handles\/3/);
  const alert = page.locator('#error');
  await alert.waitFor({ state: 'visible' });
  const text = await alert.textContent();
  assert.ok(text.includes(error.message), `the alert carries the server's message "${error.message}"`);
  assert.match(text, /taken off again/);
  await page.waitForFunction(() => window.deformPage.idle);
  assert.deepEqual(await page.evaluate(() => window.deformPage.bones), bones, 'the refused bone is gone');
  assert.ok(maxDistance(await vertices(), before) < SAME, 'the pose is as it was');
  assert.equal(await page.isDisabled('#redo'), true, 'and it is not kept for redo');
  await page.mouse.move(10, 10);
  await shot('18-bone-refused');
  assert.deepEqual(consoleErrors.slice(logged).filter((t) => !/status of 422/.test(t)), []);
});

const RING = 24; // RING_RADIUS in web/view.js

/// Clicks pin `index`, which selects it and shows its ring; resolves to
/// where the ring's knob is (page coordinates) at `deg` degrees clockwise
/// from the top.
async function ringOf(index) {
  const centre = await pagePoint((await page.evaluate(() => window.deformPage.pins))[index].target);
  await page.mouse.click(...centre);
  assert.deepEqual(await page.evaluate(() => window.deformPage.selected), { kind: 'pin', index });
  return (deg) => [centre[0] + RING * Math.cos((deg - 90) * Math.PI / 180),
                   centre[1] + RING * Math.sin((deg - 90) * Math.PI / 180)];
}

test('Alt+wheel and the ring turn a pin under LBS; under ARAP the plain wheel zooms and sends nothing', async () => {
  const pin = (await page.evaluate(() => window.deformPage.pins))[0];
  assert.equal(pin.rotate, 0);
  const before = await vertices();
  const sent = []; // the page's LBS deform requests
  const collect = (r) => { if (r.method() === 'POST' && r.url().endsWith('/deform')) sent.push(r.postDataJSON()); };
  page.on('request', collect);
  await page.mouse.move(...(await pagePoint(pin.target)));
  let n = await updates();
  await page.keyboard.down('Alt');
  for (let k = 0; k < 3; k++) await page.mouse.wheel(0, 100);
  await page.keyboard.up('Alt');
  await page.waitForFunction(() => window.deformPage.pins[0].rotate === 15);
  await settle(n);
  await page.waitForFunction(() => window.deformPage.idle);
  const turned = await vertices();
  const d = maxDistance(turned, before);
  assert.ok(d > MOVED, `turning the pin by 15° moved the vertices (by ${d.toFixed(2)})`);
  // LBS holds the pin by the vertex it snapped the point to and turns it
  // about that vertex; the translation takes the point itself onto its target.
  const handle = (await (await fetch(`${baseUrl}/v1/shapes/${sampleId}`)).json()).handles[0];
  const snap = handle.rest_from;
  const last = sent[sent.length - 1].transforms[0];
  assert.equal(last.rotate, 15, 'the pin is sent as a rotation about its rest point');
  const a = (15 * Math.PI) / 180;
  const r = [pin.point[0] - snap[0], pin.point[1] - snap[1]];
  const carried = [snap[0] + Math.cos(a) * r[0] - Math.sin(a) * r[1] + last.translate[0],
                   snap[1] + Math.sin(a) * r[0] + Math.cos(a) * r[1] + last.translate[1]];
  assert.ok(maxDistance([carried], [pin.target]) < 1e-9, 'the transform takes the point clicked onto its target');
  const v = handle.vertices[0];
  const moved = [snap[0] + last.translate[0], snap[1] + last.translate[1]];
  assert.ok(maxDistance([turned[v]], [moved]) < 1e-6, 'the handle\'s vertex moves by the pin\'s transform');
  await page.mouse.move(10, 10);
  await shot('20-pin-turned');

  // Alt+arrows turn the selected pin from the keyboard; Alt+Left does not go back a page.
  const url = page.url();
  await page.focus('#canvas');
  assert.deepEqual(await page.evaluate(() => window.deformPage.selected), { kind: 'pin', index: 0 });
  n = await updates();
  await page.keyboard.press('Alt+ArrowRight');
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.pins[0].rotate), 20);
  n = await updates();
  await page.keyboard.press('Alt+ArrowLeft');
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.pins[0].rotate), 15);
  assert.equal(page.url(), url);
  assert.ok(maxDistance(await vertices(), turned) < SAME, 'back to the pose of the wheel');

  // The three wheel notches were one step: one undo takes them all back.
  for (let k = 0; k < 2; k++) { // the two key turns
    n = await updates();
    await page.keyboard.press('Control+z');
    await settle(n);
  }
  n = await updates();
  await page.keyboard.press('Control+z');
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.pins[0].rotate), 0, 'one undo for the wheel turns');
  assert.ok(maxDistance(await vertices(), before) < SAME, 'and the pose before them');
  n = await updates();
  await page.keyboard.press('Control+Shift+z');
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.pins[0].rotate), 15);

  // The ring round the selected pin turns it too: its knob dragged a quarter
  // turn clockwise about the pin.
  const knob = await ringOf(0);
  n = await updates();
  await page.mouse.move(...knob(15));
  await page.mouse.down();
  for (let a = 25; a <= 105; a += 10) await page.mouse.move(...knob(a));
  await page.mouse.up();
  await settle(n);
  await page.waitForFunction(() => window.deformPage.idle);
  const ringTurn = await page.evaluate(() => window.deformPage.pins[0].rotate);
  assert.ok(Math.abs(ringTurn - 105) < 1, `the ring turned the pin to 105° (${ringTurn})`);
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, 2, 'no pin was added');
  await page.mouse.move(10, 10);
  await shot('20-pin-turned-by-ring');

  // Under ARAP the turned pin is sent as a position and an angle; the plain
  // wheel zooms the view: no request, no change to the pins or the pose.
  n = await updates();
  await page.selectOption('#method', 'arap');
  await settle(n);
  assert.deepEqual(sent[sent.length - 1].targets[0], { position: pin.target, angle: ringTurn },
                   'ARAP gets the turned pin as a position and an angle');
  const arap = await vertices();
  const count = sent.length;
  const u = await updates();
  const scale = await page.evaluate(() => window.deformPage.scale);
  await page.mouse.move(...(await pagePoint(pin.target)));
  await page.mouse.wheel(0, 100);
  await page.waitForTimeout(300);
  assert.ok(await page.evaluate(() => window.deformPage.scale) < scale, 'the wheel down zoomed out');
  assert.equal(await page.evaluate(() => window.deformPage.pins[0].rotate), ringTurn, 'the pin is not turned');
  assert.equal(sent.length, count, 'no deform request');
  assert.equal(await updates(), u);
  assert.ok(maxDistance(await vertices(), arap) < SAME);
  page.off('request', collect);
  await page.click('#fit');
  await page.mouse.move(10, 10);
  await shot('21-arap-bones-unused');
  assert.match(await detailsText(), /bones unused/);
});

/// Collects the page's answers to `METHOD …/<endpoint>`, in the order they
/// came, as {request: its JSON body, body: the answer's JSON}; `stop()` ends
/// the collection and resolves to them.
function collectAnswers(method, endpoint) {
  const answers = [];
  const pending = [];
  const listener = (r) => {
    if (r.request().method() !== method || !new URL(r.url()).pathname.endsWith(`/${endpoint}`) || !r.ok()) return;
    pending.push(r.json().then((body) => answers.push({ request: r.request().postDataJSON(), body })));
  };
  page.on('response', listener);
  return {
    answers,
    async stop() {
      page.off('response', listener);
      await Promise.all(pending);
      return answers;
    },
  };
}

const EXACT = 1e-9; // mesh units: a pinned point reaches its target to rounding

let exactPins; // the pins the server answered for the two pins of the next test

test('pins given as points hold those points exactly under ARAP, inside their triangles', async () => {
  let n = await updates();
  await page.selectOption('#method', 'arap');
  await page.click('#clear');
  await settle(n);
  assert.ok(maxDistance(await vertices(), restVertices) < SAME, 'no pins: the rest shape');
  const puts = collectAnswers('PUT', 'pins');
  const deforms = collectAnswers('POST', 'deform');
  // Two points between the sample's vertices (every 10 units).
  for (const p of [[213.7, 296.3], [583.6, 304.4]]) {
    n = await updates();
    await page.mouse.click(...(await pagePoint(p)));
    await settle(n);
  }
  const pins = await page.evaluate(() => window.deformPage.pins);
  assert.equal(pins.length, 2);
  n = await updates();
  const from = await pagePoint(pins[1].target);
  await page.mouse.move(...from);
  await page.mouse.down();
  await page.mouse.move(from[0] - 40, from[1] - 120, { steps: 12 });
  await page.mouse.up();
  await settle(n);
  exactPins = (await puts.stop()).at(-1).body.pins;
  const answered = (await deforms.stop()).at(-1);
  assert.deepEqual(answered.request.targets.map((t) => Array.isArray(t)), [true, true], 'unturned pins: positions');
  exactPins.forEach((r, i) => {
    assert.ok(Number.isInteger(r.triangle) && r.barycentric.length === 3,
              `pin ${i} is held inside triangle ${r.triangle}, not on a vertex`);
    assert.ok(maxDistance([r.point], [pins[i].point]) < EXACT, `pin ${i} is held at the point sent`);
  });
  const posed = answered.body.vertices;
  assert.ok(maxDistance(posed, restVertices) > MOVED, 'the drag deformed the bar');
  exactPins.forEach((r, i) => {
    const held = heldIn(r, posed, sampleTriangles);
    const d = maxDistance([held], [answered.request.targets[i]]);
    assert.ok(d < EXACT, `pin ${i}'s point is on its target (${d.toExponential(1)} units off)`);
  });
  const drawn = await page.evaluate(() => ({ pins: window.deformPage.pins, pinned: window.deformPage.pinned }));
  assert.ok(maxDistance(drawn.pinned, drawn.pins.map((p) => p.target)) < EXACT, 'and drawn there');
  await page.mouse.move(10, 10);
  await shot('36-exact-pins');
});

/// The angle of the edge a–b of `pose`, in degrees (clockwise on screen, y being down).
const edgeAngle = (pose, [a, b]) => (Math.atan2(pose[b][1] - pose[a][1], pose[b][0] - pose[a][0]) * 180) / Math.PI;
/// a − b in degrees, in (−180, 180].
const angleBetween = (a, b) => ((((a - b + 180) % 360) + 360) % 360) - 180;

test('the ring turns a pin under ARAP, and the shape about it turns the way the ring was dragged', async () => {
  const pin = (await page.evaluate(() => window.deformPage.pins))[1];
  const knob = await ringOf(1);
  const before = await vertices();
  const edge = sampleTriangles[exactPins[1].triangle].slice(0, 2); // an edge of the pin's own triangle
  const deforms = collectAnswers('POST', 'deform');
  let n = await updates();
  await page.mouse.move(...knob(0));
  await page.mouse.down();
  for (let a = 10; a <= 60; a += 10) await page.mouse.move(...knob(a)); // clockwise on screen
  await page.mouse.up();
  await settle(n);
  await page.waitForFunction(() => window.deformPage.idle);
  const answered = (await deforms.stop()).at(-1);
  const turn = await page.evaluate(() => window.deformPage.pins[1].rotate);
  assert.ok(Math.abs(turn - 60) < 1, `the ring turned the pin by 60° (${turn})`);
  assert.ok(Array.isArray(answered.request.targets[0]), 'the unturned pin is a position');
  assert.deepEqual(answered.request.targets[1], { position: pin.target, angle: turn },
                   'the turned pin is sent as a position and an angle');
  const after = answered.body.vertices;
  const turned = angleBetween(edgeAngle(after, edge), edgeAngle(before, edge));
  assert.ok(Math.abs(turned - turn) < 10,
            `the edge at the pin turned by ${turned.toFixed(1)}°, clockwise on screen as the ring was`);
  const held = heldIn(exactPins[1], after, sampleTriangles);
  assert.ok(maxDistance([held], [pin.target]) < EXACT, 'and the pin\'s point stays on its target');
  await page.mouse.move(10, 10);
  await shot('37-arap-pin-turned-by-ring');

  // Two-step ARAP turns the same pin as far, and ARAP comes back after it.
  for (const method of ['arap-two-step', 'arap']) {
    const body = await selectMethod(method);
    const edgeTurn = angleBetween(edgeAngle(body.vertices, edge), edgeAngle(before, edge));
    assert.ok(Math.abs(edgeTurn - turn) < 10, `${method}: the edge at the pin turned by ${edgeTurn.toFixed(1)}°`);
    assert.ok(maxDistance([heldIn(exactPins[1], body.vertices, sampleTriangles)], [pin.target]) < EXACT,
              `${method}: the pin's point stays on its target`);
    if (method === 'arap-two-step') await shot('38-two-step-pin-turned');
  }
});

/// Drags the pin `index` by (dx, dy) CSS pixels and waits for the pose.
async function dragPin(index, dx, dy) {
  const target = (await page.evaluate(() => window.deformPage.pins))[index].target;
  const from = await pagePoint(target);
  const n = await updates();
  await page.mouse.move(...from);
  await page.mouse.down();
  await page.mouse.move(from[0] + dx, from[1] + dy, { steps: 10 });
  await page.mouse.up();
  await settle(n);
}

/// Stores the pose on screen as the next key and waits for it.
async function addKey() {
  const count = await page.evaluate(() => window.deformPage.keys.length);
  await page.click('#key-add');
  await page.waitForFunction((k) => window.deformPage.keys.length === k + 1, count);
}

test('three keys play in order through the middle one, and download as PNG frames in a zip', async () => {
  assert.equal(await page.isDisabled('#key-play'), true, 'nothing to play before two keys');
  const keys = [];
  let n = await updates();
  await page.click('#reset');
  await settle(n);
  keys.push(await vertices());
  await addKey();
  await dragPin(1, -60, -110);
  keys.push(await vertices());
  await addKey();
  await dragPin(1, 40, 230);
  keys.push(await vertices());
  await addKey();
  assert.deepEqual(await page.evaluate(() => window.deformPage.keys), ['key-1', 'key-2', 'key-3']);
  assert.equal(await page.locator('#key-strip .key').count(), 3, 'three keys in the strip');
  for (const [i, name] of ['key-1', 'key-2', 'key-3'].entries()) {
    const stored = (await (await fetch(`${baseUrl}/v1/shapes/${sampleId}/poses/${name}`)).json()).vertices;
    assert.ok(maxDistance(stored, keys[i]) < SAME, `${name} is stored on the server as drawn`);
  }
  assert.ok(maxDistance(keys[1], keys[0]) > MOVED && maxDistance(keys[2], keys[1]) > MOVED, 'three different poses');

  // Six frames a segment: 13 frames, key 2 the seventh.
  await page.fill('#key-frames', '6');
  await page.dispatchEvent('#key-frames', 'change');
  const FRAMES = 13;
  const interpolations = collectAnswers('POST', 'interpolate');
  // Every pose the canvas shows, sampled faster than the frames come.
  await page.evaluate(({ middle, frames }) => {
    const seen = { shown: [], nearest: Infinity };
    window.playSeen = seen;
    let last = null;
    const timer = setInterval(() => {
      const v = window.deformPage.vertices;
      if (!window.deformPage.playing || window.deformPage.mode !== 'frame' || v === last) return;
      last = v;
      seen.shown.push(v);
      const d = v.reduce((m, p, i) => Math.max(m, Math.hypot(p[0] - middle[i][0], p[1] - middle[i][1])), 0);
      seen.nearest = Math.min(seen.nearest, d);
      if (seen.shown.length > frames) clearInterval(timer);
    }, 4);
  }, { middle: keys[1], frames: FRAMES });
  await page.click('#key-play');
  assert.equal(await page.getAttribute('#key-play', 'aria-pressed'), 'true');
  await page.waitForFunction((frames) => window.playSeen.shown.length > frames, FRAMES, { timeout: 20000 });
  await page.setViewportSize({ width: 1280, height: 800 });
  await page.waitForTimeout(150);
  await shot('38-keyframes-playing-1280x800');
  await page.click('#key-play'); // Stop
  assert.equal(await page.evaluate(() => window.deformPage.playing), false);
  assert.equal(await page.evaluate(() => window.deformPage.mode), 'drag', 'Stop goes back to the pins\' pose');
  const seen = await page.evaluate(() => ({ nearest: window.playSeen.nearest, shown: window.playSeen.shown }));
  assert.ok(seen.nearest < SAME, `the animation passes through the middle key (${seen.nearest})`);
  const first = seen.shown.slice(0, FRAMES);
  assert.ok(maxDistance(first[0], keys[0]) < SAME, 'it starts on the first key');
  assert.ok(maxDistance(first[6], keys[1]) < SAME, 'the middle key is frame 6');
  assert.ok(maxDistance(first[12], keys[2]) < SAME, 'and it ends on the last');
  assert.ok(maxDistance(first[3], keys[0]) > 1 && maxDistance(first[3], keys[1]) > 1, 'frames in between are neither key');
  assert.ok(maxDistance(seen.shown[FRAMES], keys[0]) < SAME, 'then it plays again from the first key');
  const asked = await interpolations.stop();
  assert.deepEqual(asked.map((a) => [a.request.from.pose, a.request.to.pose, a.request.method, a.request.t.length]),
                   [['key-1', 'key-2', 'arap', 6], ['key-2', 'key-3', 'arap', 7]],
                   'one ARAP interpolation a segment between neighbouring keys');

  // Selecting a key shows its pose.
  await page.click('#key-strip li:nth-child(2) .key');
  assert.equal(await page.evaluate(() => window.deformPage.mode), 'frame');
  assert.ok(maxDistance(await vertices(), keys[1]) < SAME, 'the second key\'s pose is shown');
  assert.equal(await page.getAttribute('#key-strip li:nth-child(2) .key', 'aria-pressed'), 'true');

  // The frames, as PNGs in a zip.
  const [download] = await Promise.all([page.waitForEvent('download'), page.click('#key-zip')]);
  assert.equal(download.suggestedFilename(), 'sample-bar-frames.zip');
  const file = path.join(tmp, 'frames.zip');
  await download.saveAs(file);
  const zip = readFileSync(file);
  assert.deepEqual([...zip.subarray(0, 4)], [0x50, 0x4b, 0x03, 0x04], 'a zip signature');
  assert.equal(zip.readUInt16LE(zip.length - 22 + 10), FRAMES, 'the end record counts one entry a frame');
  const entries = readZip(zip);
  assert.deepEqual(entries.map((e) => e.name), Array.from({ length: FRAMES }, (_, i) => `frame-${String(i).padStart(3, '0')}.png`));
  const digests = new Set();
  for (const e of entries) {
    const png = Buffer.from(e.data);
    assert.deepEqual([...png.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], `${e.name} is a PNG`);
    assert.deepEqual([png.readUInt32BE(16), png.readUInt32BE(20)], [480, 480], `${e.name} is 480×480`);
    digests.add(png.toString('base64'));
  }
  assert.equal(digests.size, FRAMES, 'every frame is a different picture');

  // On a phone the strip is one row under the canvas.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForTimeout(150);
  const box = await layout();
  assertCanvasInWindow(box, 'phone with keys');
  const strip = await page.evaluate(() => document.getElementById('timeline').getBoundingClientRect().toJSON());
  assert.ok(strip.top >= box.bottom - 0.5 && strip.bottom <= box.innerHeight && strip.height < 80,
            `the strip is one row under the canvas (${JSON.stringify(strip)})`);
  await page.mouse.move(1, 1);
  await shot('39-keyframes-390x844');
  await page.setViewportSize({ width: 1000, height: 900 });
  await page.waitForTimeout(150);

  // Delete takes the selected key off, here and on the server.
  await page.click('#key-strip li:nth-child(3) .key');
  await page.click('#key-delete');
  await page.waitForFunction(() => window.deformPage.keys.length === 2);
  const names = (await (await fetch(`${baseUrl}/v1/shapes/${sampleId}/poses`)).json()).poses.map((p) => p.name);
  assert.ok(!names.includes('key-3') && names.includes('key-2'), `key-3 is no longer stored (${names})`);
  n = await updates();
  await page.focus('#canvas');
  await page.keyboard.press('ArrowUp'); // an edit goes back to the pins' pose
  await settle(n);
  assert.equal(await page.evaluate(() => window.deformPage.mode), 'drag');
});

test('an uploaded OBJ becomes a new shape drawn on the canvas', async () => {
  // A 4×2 strip of squares, two triangles each, in pixel units.
  const lines = [];
  for (let j = 0; j <= 2; j++) for (let i = 0; i <= 4; i++) lines.push(`v ${i * 50} ${j * 50}`);
  for (let j = 0; j < 2; j++) {
    for (let i = 0; i < 4; i++) {
      const a = j * 5 + i + 1;
      lines.push(`f ${a} ${a + 1} ${a + 6}`, `f ${a} ${a + 6} ${a + 5}`);
    }
  }
  const file = path.join(tmp, 'strip.obj');
  writeFileSync(file, lines.join('\n') + '\n');
  await page.setInputFiles('#file', file);
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id, sampleId);
  assert.equal((await vertices()).length, 15);
  assert.ok(await page.locator('#blend-t').isDisabled(), 'the new shape has no poses to blend yet');
  assert.match(await page.textContent('#pose-info'), /Store poses A and B/);
  assert.equal(await page.isVisible('#weights-img'), false, 'the previous shape\'s heat map is gone');
  assert.match(await page.textContent('#shape'), /strip/);
  const { painted } = await canvasPixels();
  assert.ok(painted > 1000, `the strip is drawn (${painted} painted pixels)`);
  await page.check('#wireframe');
  await shot('05-uploaded-obj');
});

test('a part of the shape without a pin is pointed out', async () => {
  // Two squares 100 units apart: two parts, each moved only by its own pins.
  const squares = ['v 0 0', 'v 100 0', 'v 100 100', 'v 0 100', 'v 200 0', 'v 300 0', 'v 300 100', 'v 200 100',
                   'f 1 2 3', 'f 1 3 4', 'f 5 6 7', 'f 5 7 8'];
  const file = path.join(tmp, 'two-squares.obj');
  writeFileSync(file, squares.join('\n') + '\n');
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await page.setInputFiles('#file', file);
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id, before);
  assert.match(await detailsText(), /2 parts/);
  let n = await updates();
  await page.mouse.click(...(await pagePoint([50, 50])));
  await settle(n);
  assert.match(await statusText(), /^One part of the shape has no pin and stays behind/);
  await page.mouse.move(10, 10);
  await shot('27-part-without-pin');
  n = await updates();
  await page.mouse.click(...(await pagePoint([250, 50])));
  await settle(n);
  assert.match(await statusText(), /^Every part has a pin/, 'each part has a pin now');
});

test('an uploaded PNG cut-out becomes a textured shape that bends', async () => {
  const puffin = dataFile('puffin.png');
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await page.uncheck('#wireframe');
  await page.selectOption('#density', 'normal');
  await page.setInputFiles('#file', puffin);
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id, before);
  assert.match(await page.textContent('#shape'), /puffin/);
  const backend = await page.evaluate(() => window.deformPage.textured);
  assert.ok(backend === 'webgl' || backend === 'canvas', `the shape is textured (${backend})`);
  assert.match(await detailsText(), /picture 182×217/);
  const colours = await pictureColours();
  assert.ok(colours.dark > 5000, `the black back is drawn (${colours.dark} pixels)`);
  assert.ok(colours.orange > 200, `the orange feet are drawn (${colours.orange} pixels)`);
  assert.ok(colours.flat < 50, `no flat fill (${colours.flat} pixels)`);
  await shot('06-puffin-textured');

  // The 2-D canvas fallback draws the same picture.
  const id = await page.evaluate(() => window.deformPage.shapeId);
  const fallback = await context.newPage();
  try {
    await fallback.goto(`${baseUrl}/?renderer=canvas`);
    await fallback.waitForFunction(() => window.deformPage && window.deformPage.shapeId);
    await fallback.selectOption('#shape', id);
    await fallback.waitForFunction(() => window.deformPage.textured === 'canvas');
    const drawn = await pictureColours(fallback);
    assert.ok(drawn.dark > 0.8 * colours.dark && drawn.orange > 0.8 * colours.orange,
              `the fallback draws the picture too (${JSON.stringify(drawn)})`);
    await fallback.screenshot({ path: path.join(shotDir, '06-puffin-canvas-fallback.png') });
  } finally {
    await fallback.close();
  }

  // Pin the head and the feet and drag the head: the picture follows. The
  // drag starts on the pin itself, which sits on the mesh vertex nearest to
  // the click, a few pixels from it at this zoom.
  const rest = await vertices();
  const before2 = (await canvasPixels()).hash;
  await page.mouse.click(...(await pagePoint([100, 150])));
  await page.mouse.click(...(await pagePoint([60, 60])));
  await page.waitForFunction(() => window.deformPage.pins.length === 2 && window.deformPage.idle);
  const head = await pagePoint((await page.evaluate(() => window.deformPage.pins))[1].target);
  const n = await updates();
  await page.mouse.move(head[0], head[1]);
  await page.mouse.down();
  await page.mouse.move(head[0] + 60, head[1] + 20, { steps: 5 });
  await page.mouse.up();
  await settle(n);
  assert.ok(maxDistance(await vertices(), rest) > MOVED, 'the cut-out deformed');
  assert.notEqual((await canvasPixels()).hash, before2, 'the drawn picture changed');
  await shot('07-puffin-bent');
});

test('switching between cut-outs many times keeps drawing them with WebGL', async (t) => {
  const first = await page.evaluate(() => window.deformPage.shapeId);
  const backend = await page.evaluate(() => window.deformPage.textured);
  if (backend !== 'webgl') {
    t.skip(`no WebGL in this browser (${backend}): no contexts to give back`);
    return;
  }
  await page.selectOption('#density', 'coarse');
  await page.setInputFiles('#file', dataFile('puffin.png'));
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id && window.deformPage.idle,
                             first);
  const second = await page.evaluate(() => window.deformPage.shapeId);
  const warned = consoleWarnings.length;
  // Chromium keeps 16 WebGL contexts; each open of a cut-out draws it with
  // one. The loop ends on the first, which the tests below go on with.
  await page.selectOption('#shape', first);
  await page.waitForFunction((want) => window.deformPage.shapeId === want && window.deformPage.idle, first);
  for (let i = 0; i < 10; ++i) {
    for (const id of [second, first]) {
      await page.selectOption('#shape', id);
      await page.waitForFunction((want) => window.deformPage.shapeId === want && window.deformPage.idle, id);
    }
  }
  assert.equal(await page.evaluate(() => window.deformPage.textured), 'webgl');
  assert.equal(await page.evaluate(() => window.deformPage.contexts), 1, 'one WebGL context is held, for the shape open');
  const colours = await pictureColours();
  assert.ok(colours.dark > 5000 && colours.orange > 200, `the picture is drawn (${JSON.stringify(colours)})`);
  assert.deepEqual(consoleWarnings.slice(warned).filter((t) => /WebGL/.test(t)), [], 'no context is lost');
  await page.selectOption('#density', 'normal');
});

/// The colour counts of the canvas of `on` in a square of ±`half` CSS pixels
/// about the mesh point p: {red, blue, other}.
async function coloursAround(p, half = 4, on = page) {
  return on.evaluate(({ q, half }) => {
    const c = document.getElementById('canvas');
    const r = window.devicePixelRatio || 1;
    const [x, y] = window.deformPage.toScreen(q).map((v) => Math.round(v * r));
    const h = Math.round(half * r);
    const data = c.getContext('2d').getImageData(x - h, y - h, 2 * h + 1, 2 * h + 1).data;
    const counts = { red: 0, blue: 0, other: 0 };
    for (let i = 0; i < data.length; i += 4) {
      const [R, G, B] = [data[i], data[i + 1], data[i + 2]];
      if (R > 180 && G < 80 && B < 80) counts.red++;
      else if (B > 180 && R < 80 && G < 80) counts.blue++;
      else counts.other++;
    }
    return counts;
  }, { q: p, half });
}

/// The pixel of the canvas `d` CSS pixels from the mesh point p, [r, g, b].
const pixelAt = (p, d = [0, 0]) => page.evaluate(({ q, d }) => {
  const c = document.getElementById('canvas');
  const r = window.devicePixelRatio || 1;
  const [x, y] = window.deformPage.toScreen(q).map((v, k) => Math.round((v + d[k]) * r));
  return [...c.getContext('2d').getImageData(x, y, 1, 1).data.slice(0, 3)];
}, { q: p, d });

const PIN_RED = [0xd6, 0x28, 0x28]; // COLORS.pin in web/view.js
const near = (a, b, tolerance) => a.every((v, i) => Math.abs(v - b[i]) <= tolerance);

test('a cut-out meshed again at another density is a new shape with its pins, at rest, and the old one goes', async () => {
  await page.selectOption('#method', 'arap');
  await page.waitForFunction(() => window.deformPage.idle);
  assert.ok(await page.isVisible('#cutout-panel'), 'a cut-out shows its mesh controls');
  assert.equal((await page.textContent('label:has(#wireframe)')).trim(), 'Show mesh');
  const old = await page.evaluate(() => ({ id: window.deformPage.shapeId, pins: window.deformPage.pins,
                                           count: window.deformPage.vertices.length }));
  assert.equal(old.pins.length, 2);
  await page.selectOption('#remesh-density', 'fine');
  await page.click('#remesh');
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id && window.deformPage.idle,
                             old.id);
  const now = await page.evaluate(() => ({ id: window.deformPage.shapeId, pins: window.deformPage.pins,
                                           pinned: window.deformPage.pinned, rest: window.deformPage.vertices }));
  assert.ok(now.rest.length > 1.5 * old.count, `the fine mesh has more vertices (${now.rest.length} > ${old.count})`);
  assert.ok(maxDistance(now.pins.map((p) => p.point), old.pins.map((p) => p.point)) < SAME, 'the same points are pinned');
  for (const pin of now.pins) assert.deepEqual(pin.target, pin.point, 'each pin is back at rest');
  assert.ok(maxDistance(now.pinned, now.pins.map((p) => p.point)) < 1e-6, 'and held there on the new mesh');
  for (const pin of now.pins) {
    const drawn = await pixelAt(pin.target, [-3, 3]); // beside the tick, which points up from the centre
    assert.ok(near(drawn, PIN_RED, 40), `a pin is drawn at ${pin.target} (${drawn})`);
  }
  assert.match(await statusText(), new RegExp(`^Meshed again: ${now.rest.length.toLocaleString('en')} vertices ` +
                                              `\\(was ${old.count.toLocaleString('en')}\\); 2 pins kept, at rest\\.$`));
  const session = await (await fetch(`${baseUrl}/v1/shapes/${now.id}`)).json();
  assert.equal(session.pins.length, 2, 'the new session holds the pins');
  assert.equal((await fetch(`${baseUrl}/v1/shapes/${old.id}`)).status, 404, 'the old shape is deleted');
  const options = await page.$$eval('#shape option', (os) => os.map((o) => o.value));
  assert.ok(options.includes(now.id) && !options.includes(old.id), 'the list has the new shape instead of the old');
  assert.equal(await page.isDisabled('#undo'), true, 'the history starts again');
  await page.mouse.move(10, 10);
  await shot('08-puffin-remeshed-fine');
});

test('a pin outside the tighter outline of a cut-out meshed again is dropped, and the page says why', async () => {
  // A point in the 2 px margin the default expansion adds: just inside the
  // mesh, next to its leftmost vertex, outside the outline without it.
  const { rest, triangles } = await page.evaluate(async (id) => {
    const body = await (await fetch(`/v1/shapes/${id}`)).json();
    return { rest: body.mesh.vertices, triangles: body.mesh.triangles };
  }, await page.evaluate(() => window.deformPage.shapeId));
  const left = rest.reduce((best, p, i) => (p[0] < rest[best][0] ? i : best), 0);
  const tri = triangles.find((t) => t.includes(left));
  const centroid = [0, 1].map((k) => tri.reduce((sum, v) => sum + rest[v][k], 0) / 3);
  const toward = [centroid[0] - rest[left][0], centroid[1] - rest[left][1]];
  const length = Math.hypot(...toward);
  const margin = [rest[left][0] + toward[0] / length * 0.8, rest[left][1] + toward[1] / length * 0.8];
  const n = await updates();
  await page.mouse.click(...(await pagePoint(margin)));
  await settle(n);
  const pins = await page.evaluate(() => window.deformPage.pins);
  assert.equal(pins.length, 3);
  assert.ok(Math.hypot(pins[2].point[0] - margin[0], pins[2].point[1] - margin[1]) < 0.5, 'pinned in the margin');
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await page.fill('#remesh-expand', '0');
  await page.click('#remesh');
  await page.waitForFunction((id) => window.deformPage.shapeId !== id && window.deformPage.idle, before);
  assert.match(await statusText(), /; 2 pins kept, at rest; 1 pin dropped \(its point is outside the new outline\)\.$/);
  const kept = await page.evaluate(() => window.deformPage.pins.map((p) => p.point));
  assert.ok(maxDistance(kept, pins.slice(0, 2).map((p) => p.point)) < SAME, 'the other two stay');
  await page.mouse.move(10, 10);
  await shot('09-puffin-remeshed-tight');
});

test('the bones inside a cut-out meshed again come back at rest, and LBS bends the new mesh with them', async () => {
  let n = await updates();
  await page.selectOption('#method', 'lbs');
  await settle(n);
  // Shift+drag down the puffin's body draws a bone.
  n = await updates();
  let handles = nextHandles();
  await drawBone([90, 110], [110, 150]);
  assert.equal((await handles).status(), 200);
  await settle(n);
  const [bone] = await page.evaluate(() => window.deformPage.bones);
  assert.ok(bone, 'a bone was drawn');

  const before = await page.evaluate(() => window.deformPage.shapeId);
  await page.selectOption('#remesh-density', 'coarse');
  await page.click('#remesh');
  await page.waitForFunction((id) => window.deformPage.shapeId !== id && window.deformPage.idle, before);
  const bones = await page.evaluate(() => window.deformPage.bones);
  assert.equal(bones.length, 1, 'the bone is kept');
  assert.deepEqual([bones[0].restFrom, bones[0].restTo], [bone.restFrom, bone.restTo], 'the same bone');
  assert.deepEqual([bones[0].from, bones[0].to], [bone.restFrom, bone.restTo], 'back at rest');
  assert.match(await statusText(), /; 2 pins kept, at rest\. 1 bone kept, at rest\.$/);

  // Dragging its tip sends the handles of the new shape, whose weights the
  // server computes for the new mesh, and bends it.
  const rest = await vertices();
  n = await updates();
  handles = nextHandles();
  await page.mouse.move(...(await pagePoint(bones[0].to)));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([150, 150])), { steps: 8 });
  await page.mouse.up();
  const sent = await handles;
  assert.equal(sent.status(), 200);
  assert.ok(sent.url().includes(await page.evaluate(() => window.deformPage.shapeId)), 'to the new shape');
  assert.deepEqual(sent.request().postDataJSON().handles.map((h) => h.type), ['point', 'point', 'bone']);
  await settle(n);
  assert.ok(maxDistance(await vertices(), rest) > MOVED, 'the bone bends the new mesh');
  await page.mouse.move(10, 10);
  await shot('09b-puffin-remeshed-bone');
  n = await updates();
  await page.selectOption('#method', 'arap');
  await settle(n);
});

/// A bar of `size` pixels, red on its left half and blue on its right, in
/// a transparent margin of 10 pixels, as a PNG Buffer made by the page.
async function twoColourBar([w, h]) {
  const base64 = await page.evaluate(async ([w, h]) => {
    const c = new OffscreenCanvas(w + 20, h + 20);
    const ctx = c.getContext('2d');
    ctx.fillStyle = '#e00000';
    ctx.fillRect(10, 10, w / 2, h);
    ctx.fillStyle = '#0000e0';
    ctx.fillRect(10 + w / 2, 10, w / 2, h);
    const bytes = new Uint8Array(await (await c.convertToBlob({ type: 'image/png' })).arrayBuffer());
    return btoa(String.fromCharCode(...bytes));
  }, [w, h]);
  return Buffer.from(base64, 'base64');
}

test('pin depth decides which part is drawn on top where a folded bar overlaps itself, and goes to the download', async () => {
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await page.selectOption('#density', 'normal');
  await dropFile('bar.png', 'image/png', await twoColourBar([300, 40]));
  await page.waitForFunction((id) => window.deformPage.shapeId !== id && window.deformPage.idle, before);
  // Left end, middle, right end (the bar spans x 10–310, y 10–50).
  for (const p of [[25, 30], [160, 30], [295, 30]]) {
    const n = await updates();
    await page.mouse.click(...(await pagePoint(p)));
    await settle(n);
  }
  assert.equal((await page.evaluate(() => window.deformPage.pins)).length, 3);
  // Fold the right half back over the left: turn its end by 180° and take it to x 70.
  for (let i = 0; i < 36; ++i) await page.keyboard.press('Alt+ArrowRight');
  await page.waitForFunction(() => window.deformPage.idle);
  const end = await pagePoint((await page.evaluate(() => window.deformPage.pins))[2].target);
  let n = await updates();
  await page.mouse.move(...end);
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([70, 30])), { steps: 20 });
  await page.mouse.up();
  await settle(n);
  await page.mouse.move(10, 10);
  await shot('10-bar-folded');
  const overlap = [100, 22]; // under the folded-back right end, over the left half
  const stacked = async (key, colour) => {
    await page.keyboard.press(key);
    await page.waitForFunction(() => window.deformPage.idle);
    const c = await coloursAround(overlap);
    assert.ok(c[colour] > 0.8 * (c.red + c.blue + c.other), `${key}: ${colour} on top at the overlap (${JSON.stringify(c)})`);
  };
  assert.deepEqual(await page.evaluate(() => window.deformPage.selected), { kind: 'pin', index: 2 });
  await stacked(']', 'blue');
  assert.deepEqual((await page.evaluate(() => window.deformPage.pins)).map((p) => p.depth), [0, 0, 1]);
  await shot('11-bar-right-on-top');
  await stacked('[', 'red');
  assert.deepEqual((await page.evaluate(() => window.deformPage.pins)).map((p) => p.depth), [0, 0, -1]);
  await shot('12-bar-left-on-top');
  // The order the page draws in: the right end's triangles (those nearest its pin, at rest x > 227) first now.
  const first = await page.evaluate(async () => {
    const body = await (await fetch(`/v1/shapes/${window.deformPage.shapeId}`)).json();
    const t = body.mesh.triangles[window.deformPage.drawOrder[0]];
    return t.reduce((sum, v) => sum + body.mesh.vertices[v][0], 0) / 3;
  });
  assert.ok(first > 227, `the first triangle drawn is the right end's (centroid x ${first})`);
  await page.click('#pin-front');
  let c = await coloursAround(overlap);
  assert.ok(c.blue > 0.8 * (c.red + c.blue + c.other), `Bring to front: blue on top again (${JSON.stringify(c)})`);
  await page.keyboard.press('Control+z');
  await page.waitForFunction(() => window.deformPage.idle);
  c = await coloursAround(overlap);
  assert.ok(c.red > 0.8 * (c.red + c.blue + c.other), `undo: red on top again (${JSON.stringify(c)})`);

  // The download is the server's render of the pose, with the pins' depths.
  const [request, download] = await Promise.all([
    page.waitForRequest((r) => r.method() === 'POST' && r.url().endsWith('/render')),
    page.waitForEvent('download'),
    page.click('#save-png'),
  ]);
  const sent = request.postDataJSON();
  assert.deepEqual(sent.pin_depth, [0, 0, -1]);
  assert.equal(sent.vertices.length, (await vertices()).length, 'the pose on screen');
  const file = path.join(tmp, download.suggestedFilename());
  await download.saveAs(file);
  assert.equal(download.suggestedFilename(), 'bar.png');
  assert.deepEqual([...readFileSync(file).subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], 'a PNG');
});

/// Drags a file over the stage and drops it there, as a file manager would:
/// the File is built in the page from `bytes` (a Buffer). `whileOver` runs
/// between the dragover and the drop.
async function dropFile(name, type, bytes, whileOver = async () => {}) {
  await page.evaluate(({ name, type, base64 }) => {
    const data = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
    const transfer = new DataTransfer();
    transfer.items.add(new File([data], name, { type }));
    window.testTransfer = transfer;
    const stage = document.querySelector('.stage');
    for (const kind of ['dragenter', 'dragover']) {
      stage.dispatchEvent(new DragEvent(kind, { dataTransfer: transfer, bubbles: true, cancelable: true }));
    }
  }, { name, type, base64: bytes.toString('base64') });
  await whileOver();
  await page.evaluate(() => {
    const stage = document.querySelector('.stage');
    stage.dispatchEvent(new DragEvent('drop', { dataTransfer: window.testTransfer, bubbles: true, cancelable: true }));
    delete window.testTransfer;
  });
}

const GRID = { nx: 60, ny: 20, step: 10 }; // 1,200 vertices: 5 handles are past the server's 5,000 for a 200
let gridId;

test('an OBJ file dropped on the canvas becomes a new shape', async () => {
  const { nx, ny, step } = GRID;
  const lines = [];
  for (let j = 0; j < ny; j++) for (let i = 0; i < nx; i++) lines.push(`v ${i * step} ${j * step}`);
  for (let j = 0; j < ny - 1; j++) {
    for (let i = 0; i < nx - 1; i++) {
      const a = j * nx + i + 1;
      lines.push(`f ${a} ${a + 1} ${a + nx + 1}`, `f ${a} ${a + nx + 1} ${a + nx}`);
    }
  }
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await dropFile('grid.obj', 'text/plain', Buffer.from(lines.join('\n') + '\n'), async () => {
    assert.ok(await page.isVisible('.drop-hint'), 'the stage invites the drop');
    await shot('22-drop-hint');
  });
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id, before);
  assert.equal(await page.isVisible('.drop-hint'), false);
  gridId = await page.evaluate(() => window.deformPage.shapeId);
  assert.equal((await vertices()).length, nx * ny);
  assert.match(await page.textContent('#shape'), /grid \(1200 vertices\)/);
  const { painted } = await canvasPixels();
  assert.ok(painted > 1000, `the grid is drawn (${painted} painted pixels)`);
});

test('a handle set too big for one request is computed in a job, with progress shown', async () => {
  const { ny, step } = GRID;
  const y = ((ny - 1) * step) / 2;
  let n = await updates();
  await page.selectOption('#method', 'lbs');
  await settle(n);
  const rest = await vertices();
  const statuses = [];
  const collect = (r) => {
    if (r.request().method() === 'PUT' && new URL(r.url()).pathname.endsWith('/handles')) statuses.push(r.status());
  };
  page.on('response', collect);
  for (const x of [50, 170, 290, 410]) { // 4 × 1,200 = 4,800: answered at once
    n = await updates();
    await page.mouse.click(...(await pagePoint([x, y])));
    await settle(n);
  }
  assert.deepEqual(statuses, [200, 200, 200, 200]);

  // Slow the job's polls down, so that the progress stays up long enough to be seen.
  const slow = async (route) => { await new Promise((r) => setTimeout(r, 300)); await route.continue(); };
  await page.route('**/v1/jobs/*', slow);
  await page.evaluate(() => {
    const bar = document.getElementById('progress');
    window.progressSeen = [];
    new MutationObserver(() => { if (!bar.hidden) window.progressSeen.push(bar.value); })
      .observe(bar, { attributes: true });
  });
  n = await updates();
  await page.mouse.click(...(await pagePoint([530, y]))); // the fifth: 6,000
  await page.waitForSelector('#progress', { state: 'visible' });
  assert.match(await statusText(), /^Computing weights…/);
  await shot('23-weights-job');
  await settle(n);
  await page.unroute('**/v1/jobs/*', slow);
  page.off('response', collect);
  assert.deepEqual(statuses.slice(4), [202], 'the fifth handle sent the set to a job');
  const seen = await page.evaluate(() => window.progressSeen);
  assert.ok(seen.length > 0, 'the progress bar was shown');
  assert.equal(await page.isVisible('#progress'), false, 'and taken down when the weights came');
  assert.match(await detailsText(), /^LBS: .* set-up [0-9.]+ ms/);
  assert.equal(await page.locator('#weights-handle option').count(), 5);
  assert.ok(maxDistance(await vertices(), rest) < SAME, 'the new pin at rest leaves the rest shape');

  // The weights are there: a drag deforms at once, without a new set-up.
  const pin = (await page.evaluate(() => window.deformPage.pins))[4];
  n = await updates();
  await page.mouse.move(...(await pagePoint(pin.target)));
  await page.mouse.down();
  await page.mouse.move(...(await pagePoint([pin.target[0], pin.target[1] - 80])), { steps: 10 });
  await page.mouse.up();
  await settle(n);
  const drawn = await vertices();
  assert.ok(maxDistance(drawn, rest) > MOVED, 'the drag deforms the grid');
  const pinned = (await page.evaluate(() => window.deformPage.pinned))[4];
  assert.ok(Math.hypot(pinned[0] - pin.target[0], pinned[1] - pin.target[1] + 80) < 2,
            'the dragged pin\'s point follows the pointer');
  assert.equal(statuses.length, 5, 'no new set-up for the drag');
  await page.mouse.move(10, 10);
  await shot('24-grid-dragged');
});

test('the downloads hold the picture and the deformed mesh', async () => {
  const drawn = await vertices();
  const triangles = (await (await fetch(`${baseUrl}/v1/shapes/${gridId}`)).json()).mesh.triangles;
  const save = async (button) => {
    const [download] = await Promise.all([page.waitForEvent('download'), page.click(button)]);
    const file = path.join(tmp, download.suggestedFilename());
    await download.saveAs(file);
    return { name: download.suggestedFilename(), data: readFileSync(file) };
  };

  const png = await save('#save-png');
  assert.equal(png.name, 'grid.png');
  assert.deepEqual([...png.data.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], 'a PNG signature');
  const size = await page.evaluate(() => [document.getElementById('canvas').width, document.getElementById('canvas').height]);
  assert.deepEqual([png.data.readUInt32BE(16), png.data.readUInt32BE(20)], size, 'the canvas, pixel for pixel');

  const obj = await save('#save-obj');
  assert.equal(obj.name, 'grid.obj');
  const lines = obj.data.toString('utf8').split('\n');
  const v = lines.filter((l) => l.startsWith('v ')).map((l) => l.split(/\s+/).slice(1).map(Number));
  assert.equal(v.length, drawn.length, 'one v line per vertex');
  assert.equal(lines.filter((l) => l.startsWith('f ')).length, triangles.length, 'one f line per triangle');
  assert.ok(maxDistance(v.map(([x, y]) => [x, y]), drawn) < SAME, 'the OBJ holds the deformed vertices');
  assert.ok(v.every((p) => p[2] === 0), 'at z = 0');

  const json = await save('#save-json');
  assert.equal(json.name, 'grid.json');
  const mesh = JSON.parse(json.data.toString('utf8'));
  assert.equal(mesh.vertices.length, drawn.length);
  assert.ok(maxDistance(mesh.vertices, drawn) < SAME, 'the JSON holds the deformed vertices');
  assert.deepEqual(mesh.triangles, triangles);
});

test('a PNG cut-out dropped on the canvas becomes a textured shape', async () => {
  const ballerina = readFileSync(dataFile('ballerina.png'));
  const before = await page.evaluate(() => window.deformPage.shapeId);
  await dropFile('ballerina.png', 'image/png', ballerina);
  await page.waitForFunction((id) => window.deformPage.shapeId && window.deformPage.shapeId !== id, before);
  assert.match(await page.textContent('#shape'), /ballerina/);
  assert.match(await detailsText(), /picture 132×272/);
  const backend = await page.evaluate(() => window.deformPage.textured);
  assert.ok(backend === 'webgl' || backend === 'canvas', `the shape is textured (${backend})`);
  const { painted } = await canvasPixels();
  assert.ok(painted > 5000, `the dancer is drawn (${painted} painted pixels)`);
  await shot('25-ballerina-dropped');
});

test('a server error is shown on the page', async () => {
  const bad = 'v 0 0\nv 1 0\nf 1 2 3\n';
  const expected = await (await fetch(baseUrl + '/v1/shapes', {
    method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify({ obj: bad }),
  })).json();
  const file = path.join(tmp, 'broken.obj');
  writeFileSync(file, bad);
  const before = consoleErrors.length;
  await page.setInputFiles('#file', file);
  const alert = page.locator('[role="alert"]');
  await alert.waitFor({ state: 'visible' });
  assert.ok((await alert.textContent()).includes(expected.error.message),
            `the alert carries the server's message "${expected.error.message}"`);
  await shot('08-server-error');
  // The browser logs the failed request itself; nothing else may be logged.
  const unexpected = consoleErrors.slice(before).filter((t) => !/status of 422/.test(t));
  assert.deepEqual(unexpected, []);
});

test('the page fits a 360 px wide window', async () => {
  await page.setViewportSize({ width: 360, height: 800 });
  await page.waitForTimeout(100); // let the canvas observe its new size and redraw
  const width = await page.evaluate(() => document.documentElement.scrollWidth);
  assert.ok(width <= 360, `no horizontal scrolling (${width} px wide)`);
  const { painted } = await canvasPixels();
  assert.ok(painted > 100, 'the shape is still drawn');
  await shot('09-narrow');
});

test('on a server with an API key the page takes the key from its address', async () => {
  const key = 'page-test-key-0123456789abcdef';
  const port = await freePort();
  const url = `http://127.0.0.1:${port}`;
  const keyed = spawn(serverBinary, ['--host', '127.0.0.1', '--port', String(port),
                                     '--data-dir', path.join(tmp, 'keyed-data'), '--web-dir', webDir],
                      { stdio: ['ignore', 'ignore', 'inherit'], env: { ...process.env, DEFORM_API_KEY: key } });
  const tab = await context.newPage();
  try {
    await waitForServer(url, 15000);
    // Without the key: the server's 401 message on the page, no shape.
    await tab.goto(`${url}/`);
    const alert = tab.locator('[role="alert"]');
    await alert.waitFor({ state: 'visible' });
    assert.match(await alert.textContent(), /API key/);
    // With it: the sample, and the key no longer in the address.
    await tab.goto(`${url}/?with-key#key=${key}`);  // a new address: the page loads again
    await tab.waitForFunction(() => window.deformPage && window.deformPage.shapeId);
    assert.equal(new URL(tab.url()).hash, '');
    assert.match(await tab.textContent('#shape'), /sample-bar/);
    await tab.screenshot({ path: path.join(shotDir, '26-api-key.png') });
  } finally {
    await tab.close();
    const exited = new Promise((resolve) => keyed.once('exit', resolve));
    keyed.kill('SIGTERM');
    await exited;
  }
});

test('on a server that does not list shapes the page offers the sample and the shapes it knows', async () => {
  const port = await freePort();
  const url = `http://127.0.0.1:${port}`;
  const unlisted = spawn(serverBinary, ['--host', '127.0.0.1', '--port', String(port), '--list-shapes', 'off',
                                        '--data-dir', path.join(tmp, 'unlisted-data'), '--web-dir', webDir],
                         { stdio: ['ignore', 'ignore', 'inherit'] });
  const tab = await context.newPage();
  try {
    await waitForServer(url, 15000);
    const listing = await fetch(`${url}/v1/shapes`);
    assert.equal(listing.status, 403);
    assert.equal((await listing.json()).error.code, 'forbidden');
    // A shape made by another client, unknown to this browser.
    const strip = await (await fetch(`${url}/v1/shapes`, {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ name: 'unlisted-strip', mesh: { vertices: [[0, 0], [100, 0], [0, 50], [100, 50]],
                                                             triangles: [[0, 1, 3], [0, 3, 2]] } }),
    })).json();
    assert.match(strip.id, /^[0-9a-f]{32}$/);

    await tab.goto(`${url}/`);
    await tab.waitForFunction(() => window.deformPage && window.deformPage.shapeId);
    assert.match(await tab.textContent('#shape'), /sample-bar/);
    assert.doesNotMatch(await tab.textContent('#shape'), /unlisted-strip/);

    // Named in the address: offered, opened, and remembered after a reload.
    await tab.goto(`${url}/?named#shape=${strip.id}`);
    await tab.waitForFunction((id) => window.deformPage && window.deformPage.shapeId === id, strip.id);
    await tab.goto(`${url}/?again`);
    await tab.waitForFunction(() => window.deformPage && window.deformPage.shapeId);
    assert.match(await tab.textContent('#shape'), /unlisted-strip/);
    assert.match(await tab.textContent('#shape'), /sample-bar/);

    // Deleted elsewhere: forgotten.
    assert.equal((await fetch(`${url}/v1/shapes/${strip.id}`, { method: 'DELETE' })).status, 204);
    await tab.goto(`${url}/?after-delete`);
    await tab.waitForFunction(() => window.deformPage && window.deformPage.shapeId);
    assert.doesNotMatch(await tab.textContent('#shape'), /unlisted-strip/);
    assert.ok(!(await tab.evaluate(() => localStorage.getItem('deform-known-shapes'))).includes(strip.id));
  } finally {
    await tab.close();
    const exited = new Promise((resolve) => unlisted.once('exit', resolve));
    unlisted.kill('SIGTERM');
    await exited;
  }
});

// A cut-out of about 100,000 vertices dragged for DRAG_MS: the shape on the
// canvas must follow the pointer at MIN_FPS frames a second or more, each
// frame showing it otherwise than the one before. Between the server's
// answers the page draws the newest one carried along by the pins' moves
// (web/draft.js). The answers themselves, the multi-level start alone for
// the display mesh's vertices alone, are bounded by the server's solve
// (about 16 ms at this size on idle cores, 22–24 ms beside the browser's
// software WebGL on two, about 27 answers a second), so they get only a
// generous floor.
const LARGE_MAX_AREA = 0.12; // px², the mesher's largest triangle: ~100,000 vertices of data/puffin.png
const DRAG_MS = 4000;
const MOVE_MS = 8;           // between pointer moves, as a 125 Hz mouse
const MIN_FPS = 30;
const MIN_UPDATES_PER_S = 10;

test('a 100,000-vertex cut-out follows the pointer at 30 frames a second or more', async (t) => {
  const created = await (await fetch(`${baseUrl}/v1/shapes?name=puffin-large&max_area=${LARGE_MAX_AREA}`, {
    method: 'POST', headers: { 'Content-Type': 'image/png' }, body: readFileSync(dataFile('puffin.png')),
  })).json();
  assert.ok(created.vertex_count > 80000, `about 100,000 vertices (${created.vertex_count})`);
  const tab = await context.newPage();
  try {
    const sent = [];
    tab.on('request', (r) => {
      if (r.method() === 'POST' && r.url().includes('/deform')) {
        sent.push({ url: r.url(), type: r.headers()['content-type'], accept: r.headers().accept, body: r.postData() });
      }
    });
    await tab.goto(`${baseUrl}/#shape=${created.id}`);
    await tab.waitForFunction((id) => window.deformPage && window.deformPage.shapeId === id, created.id,
                              { timeout: 60000 });
    const backend = await tab.evaluate(() => window.deformPage.textured);
    if (backend !== 'webgl') {
      console.log(`WebGL is not available in this browser: the page draws with the 2-D canvas fallback (${backend}), ` +
                  'too slow for 100,000 vertices; the frame rate is not measured');
      t.skip('no WebGL');
      return;
    }
    const at = async (p) => tab.evaluate((q) => {
      const [x, y] = window.deformPage.toScreen(q);
      const r = document.getElementById('canvas').getBoundingClientRect();
      return [r.left + x, r.top + y];
    }, p);
    for (const p of [[100, 150], [60, 60]]) {
      const pins = await tab.evaluate(() => window.deformPage.pins.length);
      await tab.mouse.click(...(await at(p)));
      await tab.waitForFunction((n) => window.deformPage.pins.length > n && window.deformPage.idle, pins,
                                { timeout: 120000 });
    }
    const head = await at((await tab.evaluate(() => window.deformPage.pins))[1].target);
    await tab.mouse.move(...head);
    const before = sent.length; // the requests of the pins' clicks
    await tab.mouse.down();
    // The moves come from the page itself, every MOVE_MS as a mouse sends
    // them: moves sent from here wait for each to be handled, which on this
    // machine limits them to about 25 a second.
    const measured = await tab.evaluate(async ({ head, ms, every }) => {
      const canvas = document.getElementById('canvas');
      const stats = () => ({ frames: window.deformPage.frames, shapes: window.deformPage.shapeFrames,
                             updates: window.deformPage.updates,
                             trips: window.deformPage.roundTrips.length });
      const start = stats();
      const t0 = performance.now();
      let moves = 0;
      await new Promise((resolve) => {
        const timer = setInterval(() => {
          const a = (moves++ / 120) * 2 * Math.PI;
          canvas.dispatchEvent(new PointerEvent('pointermove', {
            clientX: head[0] + 60 * Math.sin(a), clientY: head[1] + 40 * (1 - Math.cos(a)),
            pointerId: 1, pointerType: 'mouse', buttons: 1, bubbles: true,
          }));
          if (performance.now() - t0 >= ms) {
            clearInterval(timer);
            resolve();
          }
        }, every);
      });
      const seconds = (performance.now() - t0) / 1000;
      const end = stats();
      const requests = end.trips - start.trips;
      return { seconds, moves, frames: end.frames - start.frames, shapes: end.shapes - start.shapes,
               updates: end.updates - start.updates,
               timings: requests > 0 ? window.deformPage.roundTrips.slice(-requests) : [] };
    }, { head, ms: DRAG_MS, every: MOVE_MS });
    const counts = await tab.evaluate(() => window.deformPage.triangleCounts);
    await tab.screenshot({ path: path.join(shotDir, '40-puffin-100k-while-dragged.png') }); // the draft
    await tab.mouse.up();
    await tab.waitForFunction(() => window.deformPage.idle, null, { timeout: 60000 });
    await tab.mouse.move(10, 10);
    await tab.screenshot({ path: path.join(shotDir, '41-puffin-100k-dragged.png') });

    const { seconds, moves, timings } = measured;
    const fps = measured.frames / seconds;
    const shapeFps = measured.shapes / seconds;
    const perSecond = measured.updates / seconds;
    const median = (xs) => xs.sort((a, b) => a - b)[Math.floor(xs.length / 2)];
    const trip = median(timings.map((r) => r.roundTrip));
    const solve = median(timings.map((r) => r.solve));
    const server = median(timings.map((r) => r.server));
    console.log(`100k drag: ${created.vertex_count.toLocaleString('en')} vertices, ` +
                `${created.triangle_count.toLocaleString('en')} triangles (${backend}; while dragged drawn from ` +
                `${counts.coarse.toLocaleString('en')} display triangles at half resolution), ` +
                `${seconds.toFixed(1)} s, ${moves} pointer moves: ${fps.toFixed(1)} frames/s drawn, ` +
                `${shapeFps.toFixed(1)} of them a second with the shape moved (the answers and the drafts between), ` +
                `${perSecond.toFixed(1)} answers/s received (ARAP's multi-level start alone; bounded by the server's ` +
                `solve, about 16 ms at this size on an idle machine; here its median was ` +
                `${solve.toFixed(1)} ms, its whole request ${server.toFixed(1)} ms), median round trip ${trip.toFixed(1)} ms over ${timings.length} requests`);
    // While dragged, the answers are float32 blocks of the display mesh's
    // vertices alone; the one after the drag has them all.
    assert.ok(sent.length > 1 && sent.every((r) => r.accept === 'application/octet-stream' && /dtype=float32/.test(r.url)),
              'the answers are float32 vertex blocks');
    const bodies = sent.slice(before).map((r) => (r.type === 'application/json' ? JSON.parse(r.body) : {}));
    const subsets = bodies.map((b) => b.return_vertices);
    assert.ok(bodies.slice(0, -1).every((b) => b.iterations === 0),
              'while dragged, the multi-level start alone (the pins\' set-up has coarse levels)');
    const display = await tab.evaluate(() => window.deformPage.displayVertexCount);
    assert.ok(display > 1000 && display < created.vertex_count / 10, `a display mesh of ${display} vertices`);
    assert.ok(subsets.length > 1 && subsets.slice(0, -1).every((v) => v && v.length === display),
              'the drag asks for the display mesh\'s vertices alone');
    assert.equal(subsets[subsets.length - 1], undefined, 'the request after the drag asks for every vertex');
    const session = await (await fetch(`${baseUrl}/v1/shapes/${created.id}`)).json();
    const shown = await tab.evaluate(() => window.deformPage.vertices);
    assert.equal(shown.length, created.vertex_count);
    assert.ok(maxDistance(shown, session.pose) < 1e-3, 'after the drag the page shows the whole of the session\'s pose');
    assert.ok(shapeFps >= MIN_FPS, `the shape keeps up: ${shapeFps.toFixed(1)} frames/s with it moved ≥ ${MIN_FPS}`);
    assert.ok(perSecond >= MIN_UPDATES_PER_S, `poses keep coming: ${perSecond.toFixed(1)}/s ≥ ${MIN_UPDATES_PER_S}`);
  } finally {
    await tab.close();
  }
});
