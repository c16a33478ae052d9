#!/usr/bin/env node
// Black-box audit of deform-server against hostile clients.
//
// Starts the real binary on loopback (a fresh data directory per section)
// and attacks it from outside, the way a hostile or broken client would:
//
//   1. resurrected deletes: a shape deleted while pins are PUT and poses read
//      in loops must stay deleted, in memory, on disk and after a restart;
//   2. destroyed sessions: drags, blends and interpolations towards 1e308 must
//      be refused (422) and leave the session usable, also after a restart;
//   3. slow clients: hundreds of connections that drip their heads or bodies
//      must not slow /healthz (< 1 s) nor fail drags on another session;
//   4. memory per request: no request of at most a few megabytes (and no
//      bounded 1 GiB stream) may raise the peak resident size by 1 GiB;
//   5. memory returned: resident size after uploads that were all deleted;
//   6. mutations: seeded random byte mutations of a valid request of every
//      route must never get a 5xx nor stop the process.
//
// Each section prints a table; the summary prints one PASS/FAIL line per
// goal, and the exit status is 1 when a goal is missed (2 when the audit
// could not run). Built-in modules only, so it runs wherever node 20 does.
//
//   node scripts/audit.mjs [--quick] [--server PATH] [--seed N] [--threads N]
//                          [--only 1,3,6] [--keep]
//
// --quick is the short run of the test suite (under a minute on two cores);
// without it the counts are the full ones (19 rounds, 500 slow connections,
// 8,300 mutations). --keep keeps the temporary directory (data directories
// and server logs), which is also kept whenever a goal fails.

import http from 'node:http';
import net from 'node:net';
import { spawn, spawnSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';

// ------------------------------------------------------------------ options

const USAGE = `usage: node scripts/audit.mjs [--quick] [--server PATH] [--seed N] [--threads N] [--only LIST] [--keep]
  --quick       short run (the test suite's): fewer rounds, connections and mutations
  --server PATH the deform-server binary (default: build/server/deform-server)
  --seed N      seed of the mutations and of the random control points (default 1)
  --threads N   the server's worker threads (default 4)
  --only LIST   run only these sections, e.g. 1,3
  --keep        keep the temporary directory with data and server logs`;

function parseArgs(argv) {
  const options = {
    quick: false,
    server: new URL('../build/server/deform-server', import.meta.url).pathname,
    seed: 1,
    threads: 4,
    only: null,
    keep: false,
  };
  for (let i = 0; i < argv.length; i++) {
    const arg = argv[i];
    const value = () => {
      if (i + 1 >= argv.length) fail(`${arg} needs a value`);
      return argv[++i];
    };
    const integer = (text) => {
      if (!/^\d+$/.test(text)) fail(`${arg} needs a non-negative integer, got "${text}"`);
      return Number(text);
    };
    switch (arg) {
      case '--quick': options.quick = true; break;
      case '--server': options.server = value(); break;
      case '--seed': options.seed = integer(value()) >>> 0; break;
      case '--threads': options.threads = Math.max(1, integer(value())); break;
      case '--only': options.only = new Set(value().split(',').map((s) => integer(s.trim()))); break;
      case '--keep': options.keep = true; break;
      case '--help': case '-h': console.log(USAGE); process.exit(0); break;
      default: fail(`unknown argument "${arg}"`);
    }
  }
  return options;

  function fail(message) {
    console.error(`audit: ${message}\n${USAGE}`);
    process.exit(2);
  }
}

const opts = parseArgs(process.argv.slice(2));
const P = opts.quick
  ? { mode: 'quick', rounds: 4, slowHeads: 200, slowBodies: 100, slowMs: 8_000, slowWatchMs: 10_800,
      uploads: 4, mutations: 600, warpSide: 240 }
  : { mode: 'full', rounds: 19, slowHeads: 500, slowBodies: 250, slowMs: 20_000, slowWatchMs: 26_000,
      uploads: 16, mutations: 8_300, warpSide: 620 };

// The slow-client section holds this many sockets at once; raise the soft
// limit of open files to the hard one by running again under `ulimit -n`.
function openFileLimit(pid = 'self') {
  const text = fs.readFileSync(`/proc/${pid}/limits`, 'utf8');
  const m = /^Max open files\s+(\S+)\s+(\S+)/m.exec(text);
  const number = (s) => (s === 'unlimited' ? Infinity : Number(s));
  return m ? { soft: number(m[1]), hard: number(m[2]) } : { soft: NaN, hard: NaN };
}
{
  const needed = P.slowHeads + P.slowBodies + 512;
  const { soft, hard } = openFileLimit();
  if (soft < needed && hard > soft && !process.env.DEFORM_AUDIT_RAISED) {
    const limit = String(Math.min(hard, 65_536));
    const again = spawnSync('sh', ['-c', 'ulimit -n "$1" && shift && exec "$@"', 'sh', limit,
      process.execPath, ...process.argv.slice(1)],
    { stdio: 'inherit', env: { ...process.env, DEFORM_AUDIT_RAISED: '1' } });
    process.exit(again.status ?? 2);
  }
}

if (!fs.existsSync(opts.server)) {
  console.error(`audit: no server binary at ${opts.server} (build it, or pass --server PATH)`);
  process.exit(2);
}

// ------------------------------------------------------------------ helpers

const MiB = 1024 * 1024;
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
/// A sleep that does not keep the process alive (for deadlines in races).
const deadline = (ms) => new Promise((resolve) => setTimeout(resolve, ms).unref());
const now = () => performance.now();
const workDir = fs.mkdtempSync(`${os.tmpdir()}/deform-audit-`);
const progress = (text) => process.stderr.write(`  … ${text}\n`);

/// mulberry32: a small seeded generator, uniform in [0, 1).
function rng32(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

const fmtMs = (ms) => (ms >= 10_000 ? `${(ms / 1000).toFixed(1)} s` : ms >= 1000 ? `${(ms / 1000).toFixed(2)} s` : `${ms.toFixed(1)} ms`);
const fmtMiB = (mib) => (Number.isFinite(mib) ? `${mib.toFixed(1)} MiB` : 'n/a');
const fmtBytes = (n) => (n >= MiB ? `${(n / MiB).toFixed(1)} MiB` : n >= 1024 ? `${(n / 1024).toFixed(1)} KiB` : `${n} B`);
const median = (xs) => {
  if (!xs.length) return NaN;
  const s = [...xs].sort((a, b) => a - b);
  return s[Math.floor(s.length / 2)];
};
const max = (xs) => xs.reduce((m, x) => Math.max(m, x), -Infinity);

/// "200×12 404×30", counting the values of `xs`.
function tally(xs) {
  const counts = new Map();
  for (const x of xs) counts.set(x, (counts.get(x) ?? 0) + 1);
  return [...counts.entries()].sort((a, b) => String(a[0]).localeCompare(String(b[0])))
    .map(([k, n]) => `${k}×${n}`).join(' ') || '-';
}

function printTable(title, columns, rows) {
  const widths = columns.map((c) => Math.max(c.length, ...rows.map((r) => String(r[c] ?? '').length)));
  const line = (cells) => cells.map((cell, i) => String(cell ?? '').padEnd(widths[i])).join('  ').trimEnd();
  console.log(`\n${title}\n`);
  console.log(line(columns));
  console.log(line(widths.map((w) => '-'.repeat(w))));
  for (const row of rows) console.log(line(columns.map((c) => row[c])));
}

const goals = [];
function goal(section, text, pass, detail) {
  goals.push({ section, text, pass, detail });
}

// ------------------------------------------------------------------ /proc

/// Resident and peak resident size of a process, MiB.
function memoryOf(pid) {
  const text = fs.readFileSync(`/proc/${pid}/status`, 'utf8');
  const kb = (key) => Number(new RegExp(`^${key}:\\s+(\\d+) kB`, 'm').exec(text)?.[1] ?? NaN);
  return { rss: kb('VmRSS') / 1024, hwm: kb('VmHWM') / 1024 };
}

/// Resets the peak resident size (VmHWM) to the current one.
function resetPeak(pid) {
  fs.writeFileSync(`/proc/${pid}/clear_refs`, '5');
}

function processorName() {
  try {
    const m = /^model name\s*:\s*(.+)$/m.exec(fs.readFileSync('/proc/cpuinfo', 'utf8'));
    if (m) return m[1].trim();
  } catch { /* not Linux */ }
  return os.cpus()[0]?.model ?? 'unknown';
}

// ------------------------------------------------------------------ the server

let serverStarts = 0;
const unexpectedExits = [];   // { label, exit, tail }
const liveServers = new Set();

class Server {
  constructor(label, dataDir) {
    this.label = label;
    this.dataDir = dataDir;
    this.child = null;
    this.exit = null;
    this.port = 0;
  }

  async start() {
    this.exit = null;
    this.port = 0;
    this.tail = [];
    this.logPath = `${workDir}/${this.label}-${++serverStarts}.log`;
    const log = fs.createWriteStream(this.logPath);
    const child = spawn(opts.server, ['--host', '127.0.0.1', '--port', '0', '--data-dir', this.dataDir,
      '--threads', String(opts.threads)], { stdio: ['ignore', 'pipe', 'pipe'] });
    this.child = child;
    liveServers.add(this);
    this.exited = new Promise((resolve) => child.once('exit', (code, signal) => {
      this.exit = { code, signal };
      liveServers.delete(this);
      log.end();
      if (!this.stopping) unexpectedExits.push({ label: this.label, exit: this.exit, tail: this.tail.slice(-15) });
      resolve(this.exit);
    }));
    const keep = (data) => {
      log.write(data);
      for (const line of data.toString().split('\n')) if (line) this.tail.push(line);
      if (this.tail.length > 60) this.tail.splice(0, this.tail.length - 60);
    };
    let stdout = '';
    const listening = new Promise((resolve, reject) => {
      child.stdout.on('data', (data) => {
        keep(data);
        if (this.port) return;
        stdout += data;
        const m = /listening on http:\/\/127\.0\.0\.1:(\d+)\//.exec(stdout);
        if (m) { this.port = Number(m[1]); resolve(); }
      });
      child.stderr.on('data', keep);
      child.once('error', reject);
      this.exited.then((exit) => reject(new Error(`${opts.server} exited (${exit.signal ?? exit.code}) before listening; log: ${this.logPath}`)));
      setTimeout(() => reject(new Error(`${opts.server} did not print its address within 30 s`)), 30_000).unref();
    });
    this.stopping = false;
    await listening;
    this.pid = child.pid;
    for (let i = 0; ; i++) {
      const r = await request(this.port, 'GET', '/healthz', { timeout: 5000 });
      if (r.status === 200) break;
      if (i >= 100 || !this.alive) throw new Error(`the server does not answer /healthz (${r.status || r.error})`);
      await sleep(100);
    }
    return this;
  }

  get alive() {
    return this.child !== null && this.exit === null;
  }

  /// /healthz answers 200 and the process runs.
  async healthy() {
    if (!this.alive) return false;
    const r = await request(this.port, 'GET', '/healthz', { timeout: 5000 });
    return r.status === 200 && this.alive;
  }

  memory() {
    return this.alive ? memoryOf(this.pid) : { rss: NaN, hwm: NaN };
  }

  /// SIGTERM, and the exit ({code, signal}); SIGKILL after 30 s.
  async stop() {
    if (!this.alive) return this.exit;
    this.stopping = true;
    this.child.kill('SIGTERM');
    const exit = await Promise.race([this.exited, deadline(30_000).then(() => null)]);
    if (exit) return exit;
    this.child.kill('SIGKILL');
    return { ...(await this.exited), forced: true };
  }
}

async function freshServer(label) {
  const dir = `${workDir}/${label}`;
  fs.mkdirSync(dir, { recursive: true });
  return new Server(label, dir).start();
}

// ------------------------------------------------------------------ HTTP

/// One request on a new connection (node:http, no keep-alive). Never throws:
/// a failure is { status: 0, error }.
function request(port, method, path, { body, type = 'application/json', headers = {}, timeout = 60_000 } = {}) {
  return new Promise((resolve) => {
    const t0 = now();
    const h = { ...headers };
    let data;
    if (body !== undefined) {
      data = Buffer.isBuffer(body) ? body : Buffer.from(typeof body === 'string' ? body : JSON.stringify(body));
      h['Content-Type'] = type;
      h['Content-Length'] = data.length;
    }
    let done = false;
    const finish = (result) => {
      if (done) return;
      done = true;
      result.ms = now() - t0;
      resolve(result);
    };
    const req = http.request({ host: '127.0.0.1', port, method, path, headers: h, agent: false }, (res) => {
      const chunks = [];
      res.on('data', (c) => chunks.push(c));
      res.on('end', () => finish({ status: res.statusCode, headers: res.headers, body: Buffer.concat(chunks) }));
      res.on('error', (e) => finish({ status: res.statusCode, headers: res.headers, body: Buffer.concat(chunks), error: e.code || e.message }));
    });
    req.setTimeout(timeout, () => {
      finish({ status: 0, error: 'timeout', body: Buffer.alloc(0) });
      req.destroy();
    });
    req.on('error', (e) => finish({ status: 0, error: e.code || e.message, body: Buffer.alloc(0) }));
    req.end(data);
  });
}

function parseJson(r) {
  try {
    return JSON.parse(r.body.toString());
  } catch {
    return null;
  }
}

/// "413 payload_too_large", or "0 ECONNRESET".
function describe(r) {
  if (!r.status) return `no answer (${r.error})`;
  const code = parseJson(r)?.error?.code;
  return code ? `${r.status} ${code}` : String(r.status);
}

/// The raw bytes of a request.
function requestBytes(port, method, target, { body, type, headers = {}, chunked = false, close = true } = {}) {
  let head = `${method} ${target} HTTP/1.1\r\nHost: 127.0.0.1:${port}\r\n`;
  for (const [k, v] of Object.entries(headers)) head += `${k}: ${v}\r\n`;
  let payload = Buffer.alloc(0);
  if (body !== undefined) {
    payload = Buffer.isBuffer(body) ? body : Buffer.from(typeof body === 'string' ? body : JSON.stringify(body));
    if (type) head += `Content-Type: ${type}\r\n`;
    if (chunked) {
      head += 'Transfer-Encoding: chunked\r\n';
      const parts = [];
      const third = Math.max(1, Math.ceil(payload.length / 3));
      for (let i = 0; i < payload.length; i += third) {
        const piece = payload.subarray(i, i + third);
        parts.push(Buffer.from(`${piece.length.toString(16)}\r\n`), piece, Buffer.from('\r\n'));
      }
      parts.push(Buffer.from('0\r\n\r\n'));
      payload = Buffer.concat(parts);
    } else {
      head += `Content-Length: ${payload.length}\r\n`;
    }
  }
  if (close) head += 'Connection: close\r\n';
  return Buffer.concat([Buffer.from(`${head}\r\n`, 'latin1'), payload]);
}

/// The responses in `buf` (informational ones skipped); the last may be
/// partial (its body cut short).
function parseResponses(buf) {
  const out = [];
  let off = 0;
  while (off < buf.length) {
    const end = buf.indexOf('\r\n\r\n', off);
    if (end < 0) {
      out.push({ status: -1, partial: true });
      break;
    }
    const head = buf.subarray(off, end).toString('latin1');
    const m = /^HTTP\/1\.[01] (\d{3})/.exec(head);
    if (!m) {
      out.push({ status: -1 });
      break;
    }
    const status = Number(m[1]);
    const headers = {};
    for (const line of head.split('\r\n').slice(1)) {
      const colon = line.indexOf(':');
      if (colon > 0) headers[line.slice(0, colon).trim().toLowerCase()] = line.slice(colon + 1).trim();
    }
    off = end + 4;
    if (status < 200) continue;
    if (/chunked/i.test(headers['transfer-encoding'] ?? '')) {
      const parts = [];
      for (;;) {
        const eol = buf.indexOf('\r\n', off);
        if (eol < 0) break;
        const size = parseInt(buf.subarray(off, eol).toString('latin1'), 16);
        if (!(size >= 0) || buf.length < eol + 2 + size + 2) break;
        parts.push(buf.subarray(eol + 2, eol + 2 + size));
        off = eol + 2 + size + 2;
        if (size === 0) break;
      }
      out.push({ status, headers, body: Buffer.concat(parts) });
      continue;
    }
    const length = headers['content-length'] !== undefined ? Number(headers['content-length']) : buf.length - off;
    const body = buf.subarray(off, off + length);
    out.push({ status, headers, body, partial: body.length < length });
    off += length;
  }
  return out;
}

/// Sends `data` on a new connection, half-closes, and collects every answer
/// until the server closes (or `timeout`). Never throws.
function rawExchange(port, data, { timeout = 10_000, halfClose = true } = {}) {
  return new Promise((resolve) => {
    const t0 = now();
    const chunks = [];
    let error = null;
    let timedOut = false;
    let firstByteMs = NaN;
    const sock = net.connect({ host: '127.0.0.1', port });
    const timer = setTimeout(() => { timedOut = true; sock.destroy(); }, timeout);
    sock.on('connect', () => {
      sock.write(data);
      if (halfClose) sock.end();
    });
    sock.on('data', (c) => {
      if (!chunks.length) firstByteMs = now() - t0;
      chunks.push(c);
    });
    sock.on('error', (e) => { error = e.code || e.message; });
    sock.on('close', () => {
      clearTimeout(timer);
      resolve({ responses: parseResponses(Buffer.concat(chunks)), error, timedOut, ms: now() - t0, firstByteMs });
    });
  });
}

/// A raw exchange's first answer as a request() result.
function firstAnswer(x) {
  const r = x.responses.find((a) => a.status > 0);
  return r ? { status: r.status, body: r.body ?? Buffer.alloc(0), ms: x.firstByteMs }
    : { status: 0, error: x.timedOut ? 'timeout' : x.error ?? 'closed without an answer', body: Buffer.alloc(0), ms: x.ms };
}

// ------------------------------------------------------------------ payloads

const STRIP = {
  vertices: [[0, 0], [1, 0], [2, 0], [3, 0], [0, 1], [1, 1], [2, 1], [3, 1]],
  triangles: [[0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6]],
};
const STRIP_PINS = { pins: [{ vertex: 0 }, { vertex: 4 }, { vertex: 3 }, { vertex: 7 }] };
const STRIP_DRAG = { method: 'arap', targets: [[0, 0], [0, 1], [2, 2], [1.5, 2.8]], iterations: 20 };

/// An nx×ny grid of vertices `step` apart (plus `jitter`), two triangles a cell.
function gridMesh(nx, ny, step = 1, jitter = null) {
  const vertices = [];
  for (let j = 0; j < ny; j++) {
    for (let i = 0; i < nx; i++) {
      const dx = jitter ? (jitter() - 0.5) * 0.2 * step : 0;
      const dy = jitter ? (jitter() - 0.5) * 0.2 * step : 0;
      vertices.push([i * step + dx, j * step + dy]);
    }
  }
  const triangles = [];
  for (let j = 0; j + 1 < ny; j++) {
    for (let i = 0; i + 1 < nx; i++) {
      const a = j * nx + i;
      triangles.push([a, a + 1, a + nx + 1], [a, a + nx + 1, a + nx]);
    }
  }
  return { vertices, triangles };
}

const allFinite = (rows) => Array.isArray(rows) && rows.length > 0 &&
  rows.every((p) => Array.isArray(p) && p.every((x) => typeof x === 'number' && Number.isFinite(x)));

// PNG, written by hand: CRC-32, Adler-32 and a fixed-Huffman deflate that
// codes runs as distance-1 matches (enough for flat test pictures).
const CRC_TABLE = (() => {
  const t = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    t[n] = c >>> 0;
  }
  return t;
})();
function crc32(buf) {
  let c = 0xffffffff;
  for (let i = 0; i < buf.length; i++) c = CRC_TABLE[(c ^ buf[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}
function adler32(buf) {
  let a = 1;
  let b = 0;
  for (let i = 0; i < buf.length; i++) {
    a += buf[i];
    if (a >= 65521) a -= 65521;
    b += a;
    if (b >= 65521) b -= 65521;
  }
  return ((b << 16) | a) >>> 0;
}

const LENGTH_BASE = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
const LENGTH_EXTRA = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];

function deflateRuns(data) {
  let bytes = new Uint8Array(1024);
  let size = 0;
  let acc = 0;
  let nbits = 0;
  const pushBit = (bit) => {
    acc |= bit << nbits;
    if (++nbits === 8) {
      if (size === bytes.length) {
        const grown = new Uint8Array(bytes.length * 2);
        grown.set(bytes);
        bytes = grown;
      }
      bytes[size++] = acc;
      acc = 0;
      nbits = 0;
    }
  };
  const bits = (value, count) => { for (let i = 0; i < count; i++) pushBit((value >>> i) & 1); };
  const huffman = (code, length) => { for (let i = length - 1; i >= 0; i--) pushBit((code >>> i) & 1); };
  const symbol = (v) => {
    if (v < 144) huffman(0x30 + v, 8);
    else if (v < 256) huffman(0x190 + v - 144, 9);
    else if (v < 280) huffman(v - 256, 7);
    else huffman(0xc0 + v - 280, 8);
  };
  const match = (length) => {
    let k = LENGTH_BASE.length - 1;
    if (length < 258) { k = LENGTH_BASE.length - 2; while (LENGTH_BASE[k] > length) k--; }
    symbol(257 + k);
    bits(length - LENGTH_BASE[k], LENGTH_EXTRA[k]);
    huffman(0, 5);   // distance 1
  };
  bits(1, 1);   // the last block
  bits(1, 2);   // fixed Huffman codes
  for (let i = 0; i < data.length;) {
    const b = data[i];
    let j = i + 1;
    while (j < data.length && data[j] === b) j++;
    symbol(b);
    let run = j - i - 1;
    while (run >= 3) {
      const length = Math.min(run, 258);
      match(length);
      run -= length;
    }
    for (; run > 0; run--) symbol(b);
    i = j;
  }
  symbol(256);
  if (nbits) { bytes[size++] = acc; }
  return Buffer.from(bytes.subarray(0, size));
}

function pngChunk(type, data) {
  const head = Buffer.alloc(8);
  head.writeUInt32BE(data.length, 0);
  head.write(type, 4, 'latin1');
  const crc = Buffer.alloc(4);
  crc.writeUInt32BE(crc32(Buffer.concat([head.subarray(4), data])));
  return Buffer.concat([head, data, crc]);
}

/// An 8-bit grey PNG of width×height whose pixel (x, y) is shade(x, y)
/// (default black). With `rawBytes`, only that many bytes of the image data
/// are stored (a picture that declares more than it holds).
function greyPng(width, height, shade = null, rawBytes = null) {
  const rowBytes = width + 1;
  const total = rawBytes ?? rowBytes * height;
  const raw = Buffer.alloc(total);
  if (shade) {
    for (let y = 0; y < height && y * rowBytes < total; y++)
      for (let x = 0; x < width; x++) raw[y * rowBytes + 1 + x] = shade(x, y);
  }
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(width, 0);
  ihdr.writeUInt32BE(height, 4);
  ihdr[8] = 8;   // bit depth
  ihdr[9] = 0;   // grey
  const adler = Buffer.alloc(4);
  adler.writeUInt32BE(adler32(raw));
  const zlib = Buffer.concat([Buffer.from([0x78, 0x01]), deflateRuns(raw), adler]);
  return Buffer.concat([Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]),
    pngChunk('IHDR', ihdr), pngChunk('IDAT', zlib), pngChunk('IEND', Buffer.alloc(0))]);
}

/// A little-endian baseline TIFF: entries [tag, type, values] (type 3 SHORT,
/// 4 LONG), the strip data last. StripOffsets is filled in.
function tiff(entries, strip) {
  const TYPE_SIZE = { 3: 2, 4: 4 };
  const sorted = [...entries].sort((a, b) => a[0] - b[0]);
  const ifdSize = 2 + sorted.length * 12 + 4;
  let extra = 8 + ifdSize;
  const extras = [];
  const layout = sorted.map(([tag, type, values]) => {
    const bytes = TYPE_SIZE[type] * values.length;
    if (bytes <= 4) return { tag, type, values, offset: null };
    const offset = extra;
    extra += bytes + (bytes & 1);
    extras.push({ offset, type, values });
    return { tag, type, values, offset };
  });
  const stripOffset = extra;
  const buf = Buffer.alloc(stripOffset + strip.length);
  buf.write('II', 0, 'latin1');
  buf.writeUInt16LE(42, 2);
  buf.writeUInt32LE(8, 4);
  buf.writeUInt16LE(sorted.length, 8);
  const put = (type, offset, v) => (type === 3 ? buf.writeUInt16LE(v, offset) : buf.writeUInt32LE(v, offset));
  layout.forEach((e, i) => {
    const at = 10 + i * 12;
    buf.writeUInt16LE(e.tag, at);
    buf.writeUInt16LE(e.type, at + 2);
    buf.writeUInt32LE(e.values.length, at + 4);
    const values = e.tag === 273 ? [stripOffset] : e.values;
    if (e.offset === null) values.forEach((v, k) => put(e.type, at + 8 + k * TYPE_SIZE[e.type], v));
    else buf.writeUInt32LE(e.offset, at + 8);
  });
  buf.writeUInt32LE(0, 10 + sorted.length * 12);
  for (const e of extras) e.values.forEach((v, k) => put(e.type, e.offset + k * TYPE_SIZE[e.type], v));
  strip.copy(buf, stripOffset);
  return buf;
}

/// A grey width×height TIFF, 8 bits, one strip.
function greyTiff(width, height, shade) {
  const strip = Buffer.alloc(width * height);
  for (let y = 0; y < height; y++) for (let x = 0; x < width; x++) strip[y * width + x] = shade(x, y);
  return tiff([[256, 4, [width]], [257, 4, [height]], [258, 3, [8]], [259, 3, [1]], [262, 3, [1]],
    [273, 4, [0]], [277, 3, [1]], [278, 4, [height]], [279, 4, [strip.length]], [284, 3, [1]]], strip);
}

/// A multipart/form-data body: fields { name: string } and files
/// { name: { filename, type, content } }.
function multipart(fields, files) {
  const boundary = 'deformaudit7MA4YWxkTrZu0gW';
  const parts = [];
  for (const [name, value] of Object.entries(fields))
    parts.push(Buffer.from(`--${boundary}\r\nContent-Disposition: form-data; name="${name}"\r\n\r\n${value}\r\n`));
  for (const [name, f] of Object.entries(files)) {
    parts.push(Buffer.from(`--${boundary}\r\nContent-Disposition: form-data; name="${name}"; filename="${f.filename}"\r\nContent-Type: ${f.type}\r\n\r\n`));
    parts.push(f.content, Buffer.from('\r\n'));
  }
  parts.push(Buffer.from(`--${boundary}--\r\n`));
  return { body: Buffer.concat(parts), type: `multipart/form-data; boundary=${boundary}` };
}

const squareShade = (size) => (x, y) => (x >= size / 4 && x < (3 * size) / 4 && y >= size / 4 && y < (3 * size) / 4 ? 255 : 0);

// ------------------------------------------------------------------ 1. resurrected deletes

function leftoverFiles(dataDir, id) {
  let names = [];
  try {
    names = fs.readdirSync(`${dataDir}/shapes`);
  } catch { /* no directory yet */ }
  return names.filter((name) => name.startsWith(`${id}.`) && name !== `${id}.deleted`);
}

async function sectionResurrection() {
  const server = await freshServer('resurrect');
  const mesh = JSON.stringify({ name: 'grid80', mesh: gridMesh(80, 80, 0.1) });
  const rows = [];
  const deleted = [];
  let resurrected = 0;
  let total5xx = 0;
  let totalRequests = 0;
  for (let round = 1; round <= P.rounds; round++) {
    const t0 = now();
    const created = await request(server.port, 'POST', '/v1/shapes', { body: mesh });
    const id = parseJson(created)?.id;
    if (created.status !== 201 || !id) {
      rows.push({ case: `round ${round}`, requests: 1, result: `FAIL: upload answered ${describe(created)}`, time: fmtMs(now() - t0) });
      resurrected++;
      continue;
    }
    const statuses = [];
    let lateAnswers = 0;       // sent after the DELETE was answered, yet not 404
    let deleteAnswered = Infinity;
    let running = true;
    const loop = async (index) => {
      let k = 1 + index * 997;
      while (running) {
        const sentAt = now();
        const r = index < 2
          ? await request(server.port, 'PUT', `/v1/shapes/${id}/pins`, { body: { pins: [{ vertex: 0 }, { vertex: k }] } })
          : await request(server.port, 'GET', `/v1/shapes/${id}/poses`);
        k = 1 + ((k * 31 + 17) % 6399);
        statuses.push(r.status || r.error);
        if (sentAt > deleteAnswered && r.status !== 404) lateAnswers++;
        if (!r.status) await sleep(5);
      }
    };
    const loops = [0, 1, 2, 3].map(loop);
    await sleep(300);
    const del = await request(server.port, 'DELETE', `/v1/shapes/${id}`);
    deleteAnswered = now();
    await sleep(1500);
    const after = await request(server.port, 'GET', `/v1/shapes/${id}`);
    running = false;
    await Promise.all(loops);
    await sleep(100);
    const files = leftoverFiles(server.dataDir, id);
    const n5xx = statuses.filter((s) => s >= 500).length;
    total5xx += n5xx;
    totalRequests += statuses.length + 3;
    const problems = [];
    if (del.status !== 204) problems.push(`DELETE ${describe(del)}`);
    if (after.status !== 404) problems.push(`GET after 1.5 s ${describe(after)}`);
    if (lateAnswers) problems.push(`${lateAnswers} later requests not 404`);
    if (files.length) problems.push(`files left: ${files.join(',')}`);
    if (n5xx) problems.push(`${n5xx} 5xx`);
    if (problems.length) resurrected++;
    deleted.push(id);
    rows.push({
      case: `round ${round} (${id.slice(0, 8)})`,
      requests: `${statuses.length} (${tally(statuses)})`,
      result: problems.length ? `FAIL: ${problems.join('; ')}` : 'deleted: 404, no file but the tombstone',
      time: fmtMs(now() - t0),
    });
    if (!opts.quick) progress(`resurrection round ${round}/${P.rounds}`);
  }

  // A restart reads the directory again: every deleted id must stay deleted.
  const t0 = now();
  const stopped = await server.stop();
  await server.start();
  const back = [];
  for (const id of deleted) {
    const r = await request(server.port, 'GET', `/v1/shapes/${id}`);
    const files = leftoverFiles(server.dataDir, id);
    if (r.status !== 404 || files.length) back.push(`${id.slice(0, 8)}: ${describe(r)}${files.length ? ` files ${files.join(',')}` : ''}`);
  }
  resurrected += back.length;
  rows.push({
    case: 'restart on the same data dir',
    requests: deleted.length,
    result: back.length ? `FAIL: ${back.join('; ')}` : `all ${deleted.length} still 404 (stop: exit ${stopped.signal ?? stopped.code})`,
    time: fmtMs(now() - t0),
  });
  const alive = await server.healthy();
  await server.stop();
  printTable('1. Resurrected deletes: pins PUT and poses read in 4 loops, DELETE after 0.3 s, GET 1.5 s later',
    ['case', 'requests', 'result', 'time'], rows);
  goal(1, '0 resurrected sessions, 0 5xx', resurrected === 0 && total5xx === 0 && alive && stopped.code === 0,
    `${resurrected} of ${P.rounds} deleted sessions came back or left files; ${total5xx} 5xx in ${totalRequests} requests`);
}

// ------------------------------------------------------------------ 2. destroyed sessions

async function sectionDestroyed() {
  const server = await freshServer('destroy');
  const port = server.port;
  const rows = [];
  let destroyed = 0;
  let wrongAnswers = 0;
  const setup = [];
  const created = await request(port, 'POST', '/v1/shapes', { body: { name: 'strip', mesh: STRIP } });
  const id = parseJson(created)?.id;
  if (!id) throw new Error(`cannot create the strip: ${describe(created)}`);
  setup.push(await request(port, 'PUT', `/v1/shapes/${id}/pins`, { body: STRIP_PINS }));
  setup.push(await request(port, 'POST', `/v1/shapes/${id}/deform`, { body: STRIP_DRAG }));
  setup.push(await request(port, 'POST', `/v1/shapes/${id}/poses`, { body: { name: 'A' } }));
  setup.push(await request(port, 'PUT', `/v1/shapes/${id}/handles`,
    { body: { handles: [{ type: 'point', vertex: 0 }, { type: 'point', vertex: 3 }] } }));
  const bad = setup.find((r) => r.status !== 200 && r.status !== 201);
  if (bad) throw new Error(`cannot set up the strip: ${describe(bad)}`);

  const H = 1e308;
  const huge8 = STRIP.vertices.map(([x, y], i) => [i % 2 ? -H : H, y ? H : -H]);
  const normalDrag = () => request(port, 'POST', `/v1/shapes/${id}/deform`, { body: STRIP_DRAG });
  const normalBlend = () => request(port, 'POST', `/v1/shapes/${id}/deform`,
    { body: { method: 'lbs', transforms: [{ target: [0, 0] }, { target: [3.5, 0.5] }] } });
  // [case, body, route, strict]: strict ones must be 422 (their results
  // overflow); the others may also be 200 with finite numbers (a pose near
  // 1e308 is what those targets ask for), as long as the session survives.
  const far = [[0, 0], [0, 1], [H, H], [-H, H]];
  const cases = [
    ['arap towards 1e308', { method: 'arap', targets: far }, 'deform', true],
    ['tps towards 1e308', { method: 'tps', targets: far }, 'deform', true],
    ['arap-two-step towards 1e308', { method: 'arap-two-step', targets: far }, 'deform', false],
    ['mls-rigid towards 1e308', { method: 'mls-rigid', targets: far }, 'deform', false],
    ['lbs, 1e308 matrices', { method: 'lbs', transforms: [[[H, 0, H], [0, H, H]], [[1, 0, -H], [0, 1, H]]] }, 'deform', true],
    ['lbs, scale and translate 1e308', { method: 'lbs', transforms: [{ scale: H, translate: [H, H] }, { target: [H, -H] }] }, 'deform', false],
    ['interpolate arap to 1e308 vertices', { from: 'rest', to: { vertices: huge8 }, t: [0, 0.5, 1], method: 'arap' }, 'interpolate', true],
    ['interpolate linear to 1e308, t = 2', { from: 'rest', to: { vertices: huge8 }, t: [2], method: 'linear' }, 'interpolate', true],
  ];
  const stored = await request(port, 'POST', `/v1/shapes/${id}/poses`, { body: { name: 'huge', vertices: huge8 } });
  const storedHuge = stored.status === 200 || stored.status === 201;
  rows.push({ case: 'store a pose of 1e308 vertices', answer: describe(stored), 'after: drag, blend, drag, pose': '', result: storedHuge || stored.status === 422 ? 'ok' : 'FAIL: expected 201 or 422' });
  if (!storedHuge && stored.status !== 422) wrongAnswers++;
  if (storedHuge) cases.push(['interpolate arap to the stored 1e308 pose', { from: 'rest', to: { pose: 'huge' }, t: [0.5], method: 'arap' }, 'interpolate', true]);

  for (const [name, body, route, strict] of cases) {
    const t0 = now();
    const r = await request(port, 'POST', `/v1/shapes/${id}/${route}`, { body });
    const answered = parseJson(r);
    const finiteAnswer = r.status === 200 && allFinite(answered?.vertices ?? answered?.frames?.flatMap((f) => f.vertices));
    const answerOk = r.status === 422 || (!strict && finiteAnswer);
    if (!answerOk) wrongAnswers++;
    // The next normal drag (ARAP starts from the pose the hostile request
    // left), a normal blend (which replaces the pose), a drag again.
    const drag = await normalDrag();
    const blend = await normalBlend();
    const again = await normalDrag();
    const shape = await request(port, 'GET', `/v1/shapes/${id}`);
    const dragOk = drag.status === 200 && allFinite(parseJson(drag)?.vertices);
    const blendOk = blend.status === 200 && allFinite(parseJson(blend)?.vertices);
    const againOk = again.status === 200 && allFinite(parseJson(again)?.vertices);
    const poseOk = shape.status === 200 && allFinite(parseJson(shape)?.pose);
    if (!dragOk || !blendOk || !againOk || !poseOk) destroyed++;
    const problems = [];
    if (!answerOk) problems.push(strict ? 'expected 422' : 'expected 422 or finite numbers');
    if (!dragOk) problems.push(`next drag ${describe(drag)}`);
    if (!blendOk) problems.push(`blend ${describe(blend)}`);
    if (!againOk) problems.push(`drag after the blend ${describe(again)}`);
    if (!poseOk) problems.push(`pose ${describe(shape)}`);
    rows.push({
      case: name,
      answer: `${describe(r)}${r.status === 200 ? (finiteAnswer ? ', finite' : ', NOT finite') : ''}`,
      'after: drag, blend, drag, pose': `${drag.status} ${blend.status} ${again.status} ${shape.status}${dragOk && blendOk && againOk && poseOk ? ', finite' : ''}`,
      result: problems.length ? `FAIL: ${problems.join('; ')}` : 'ok',
      time: fmtMs(now() - t0),
    });
  }

  // A restart reads the session back: the shape, its pins and its poses.
  const t0 = now();
  const stopped = await server.stop();
  await server.start();
  const shape = await request(server.port, 'GET', `/v1/shapes/${id}`);
  const poses = await request(server.port, 'GET', `/v1/shapes/${id}/poses`);
  const drag = await request(server.port, 'POST', `/v1/shapes/${id}/deform`, { body: STRIP_DRAG });
  const s = parseJson(shape);
  const names = (parseJson(poses)?.poses ?? []).map((p) => p.name);
  const restartOk = shape.status === 200 && s?.pins?.length === 4 && allFinite(s?.pose) && names.includes('A') &&
    drag.status === 200 && allFinite(parseJson(drag)?.vertices) && stopped.code === 0;
  if (!restartOk) destroyed++;
  rows.push({
    case: 'restart on the same data dir',
    answer: `shape ${shape.status}, poses ${poses.status}, drag ${drag.status}`,
    'after: drag, blend, drag, pose': `${s?.pins?.length ?? 0} pins, poses [${names.join(', ')}]`,
    result: restartOk ? 'ok' : 'FAIL: the session did not come back whole',
    time: fmtMs(now() - t0),
  });
  const alive = await server.healthy();
  await server.stop();
  printTable('2. Destroyed sessions: the README strip pinned at 0, 4, 3, 7; each hostile request, then a normal drag',
    ['case', 'answer', 'after: drag, blend, drag, pose', 'result', 'time'], rows);
  goal(2, '0 destroyed sessions; overflowing drags, blends and interpolations 422', destroyed === 0 && wrongAnswers === 0 && alive,
    `${destroyed} destroyed of ${cases.length} hostile requests and a restart; ${wrongAnswers} unexpected answers to the hostile requests`);
}

// ------------------------------------------------------------------ 3. slow clients

async function sectionSlowClients() {
  const server = await freshServer('slow');
  const port = server.port;
  // The drags' session: a 30×30 grid pinned at its corners.
  const created = await request(port, 'POST', '/v1/shapes', { body: { name: 'grid30', mesh: gridMesh(30, 30, 0.1) } });
  const id = parseJson(created)?.id;
  const pins = await request(port, 'PUT', `/v1/shapes/${id}/pins`, { body: { pins: [{ vertex: 0 }, { vertex: 29 }, { vertex: 870 }, { vertex: 899 }] } });
  if (!id || pins.status !== 200) throw new Error(`cannot set up the drag session: ${describe(created)}, ${describe(pins)}`);
  const dragBody = (t) => ({ method: 'arap', targets: [[0, 0], [2.9, 0], [0, 2.9], [2.9 + 0.5 * Math.sin(t), 2.9 + 0.5 * Math.cos(t)]], iterations: 10 });
  await request(port, 'POST', `/v1/shapes/${id}/deform`, { body: dragBody(0) });

  const clientLimit = openFileLimit();
  const serverLimit = openFileLimit(server.pid);
  const sockets = [];
  const tStart = now();
  const open = (kind, index) => new Promise((resolve) => {
    const s = { kind, index, openedAt: NaN, closedAt: NaN, answer: null, error: null, connected: false, sock: null };
    const sock = net.connect({ host: '127.0.0.1', port });
    s.sock = sock;
    sock.setNoDelay(true);
    sock.on('connect', () => {
      s.connected = true;
      s.openedAt = now();
      if (kind === 'head') {
        sock.write(`POST /v1/shapes HTTP/1.1\r\nHost: 127.0.0.1:${port}\r\n`);
      } else {
        sock.write(`POST /v1/shapes HTTP/1.1\r\nHost: 127.0.0.1:${port}\r\nContent-Type: application/json\r\nContent-Length: 1000\r\n\r\n`);
      }
      resolve(s);
    });
    sock.on('data', (d) => { if (!s.answer) s.answer = d.toString('latin1').split('\r\n')[0]; });
    sock.on('error', (e) => { s.error = e.code || e.message; });
    sock.on('close', () => { s.closedAt = now(); if (!s.connected) resolve(s); });
    sockets.push(s);
  });
  for (let i = 0; i < P.slowHeads; i += 50) await Promise.all(Array.from({ length: Math.min(50, P.slowHeads - i) }, (_, k) => open('head', i + k)));
  for (let i = 0; i < P.slowBodies; i += 50) await Promise.all(Array.from({ length: Math.min(50, P.slowBodies - i) }, (_, k) => open('body', i + k)));
  const openedMs = now() - tStart;
  let tick = 0;
  const drip = setInterval(() => {
    tick++;
    for (const s of sockets) {
      if (!s.connected || !Number.isNaN(s.closedAt) || s.sock.destroyed) continue;
      s.sock.write(s.kind === 'head' ? `X-Slow-${tick}: ${s.index}\r\n` : ' ');
    }
  }, 5000);

  // Probes while they last: /healthz on fresh connections every 250 ms, and
  // drags back to back on the other session.
  const health = [];
  const drags = [];
  let running = true;
  const healthLoop = (async () => {
    while (running) {
      const next = now() + 250;
      const r = await request(port, 'GET', '/healthz', { timeout: 5000 });
      health.push(r);
      const wait = next - now();
      if (wait > 0) await sleep(wait);
    }
  })();
  const dragLoop = (async () => {
    let t = 0;
    while (running) {
      const r = await request(port, 'POST', `/v1/shapes/${id}/deform`, { body: dragBody((t += 0.3)), timeout: 10_000 });
      drags.push(r);
      if (!r.status) await sleep(50);
    }
  })();
  await sleep(P.slowMs);
  running = false;
  await Promise.all([healthLoop, dragLoop]);
  // Watch the server close the slow connections (the head deadline is 10 s
  // from the accept, the body's 20 s plus 1 s per 16 KiB from the head's end).
  while (now() - tStart < P.slowWatchMs && sockets.some((s) => s.connected && Number.isNaN(s.closedAt))) await sleep(200);
  clearInterval(drip);
  const stillOpen = (kind) => sockets.filter((s) => s.kind === kind && s.connected && Number.isNaN(s.closedAt)).length;
  const summary = (kind, label) => {
    const mine = sockets.filter((s) => s.kind === kind);
    const closed = mine.filter((s) => !Number.isNaN(s.closedAt) && s.connected);
    const after = closed.map((s) => (s.closedAt - s.openedAt) / 1000);
    const openCount = stillOpen(kind);
    const watched = `${(P.slowWatchMs / 1000).toFixed(1)} s`;
    return {
      case: label,
      count: `${mine.length} (${mine.filter((s) => s.connected).length} connected)`,
      result: closed.length
        ? `server closed ${closed.length} at ${Math.min(...after).toFixed(1)}–${max(after).toFixed(1)} s, answers: ${tally(closed.map((s) => s.answer ?? `none${s.error ? ` (${s.error})` : ''}`))}${openCount ? `; ${openCount} still open at ${watched}` : ''}`
        : `${openCount} still open at ${watched}`,
      time: '',
    };
  };
  const healthMs = health.map((r) => r.ms);
  const dragMs = drags.map((r) => r.ms);
  const healthOk = health.length > 0 && health.every((r) => r.status === 200) && max(healthMs) < 1000;
  const dragsOk = drags.length > 0 && drags.every((r) => r.status === 200 && allFinite(parseJson(r)?.vertices));
  const rows = [
    summary('head', 'slow heads: request line, then a header line every 5 s'),
    summary('body', 'slow bodies: Content-Length 1000, a byte every 5 s'),
    {
      case: `/healthz every 250 ms for ${(P.slowMs / 1000).toFixed(0)} s (new connections)`,
      count: health.length,
      result: `${tally(health.map((r) => r.status || r.error))}; median ${fmtMs(median(healthMs))}, max ${fmtMs(max(healthMs))}`,
      time: fmtMs(max(healthMs)),
    },
    {
      case: 'ARAP drags on another session (900 vertices, back to back)',
      count: drags.length,
      result: `${tally(drags.map((r) => r.status || r.error))}; median ${fmtMs(median(dragMs))}, max ${fmtMs(max(dragMs))}`,
      time: fmtMs(max(dragMs)),
    },
    {
      case: 'open-file limits (soft/hard)',
      count: '',
      result: `audit ${clientLimit.soft}/${clientLimit.hard}, server ${serverLimit.soft}/${serverLimit.hard}; ${sockets.length} slow connections opened in ${fmtMs(openedMs)}`,
      time: '',
    },
  ];
  for (const s of sockets) s.sock.destroy();
  const alive = await server.healthy();
  const stopped = await server.stop();
  printTable(`3. Slow clients: ${P.slowHeads} dripping heads and ${P.slowBodies} dripping bodies for ${(P.slowMs / 1000).toFixed(0)} s`,
    ['case', 'count', 'result', 'time'], rows);
  goal(3, '/healthz < 1 s during slow connections, every drag 200', healthOk && dragsOk && alive && stopped.code === 0,
    `max /healthz ${fmtMs(max(healthMs))} over ${health.length}; drags ${tally(drags.map((r) => r.status || r.error))}`);
}

// ------------------------------------------------------------------ 4. memory per request

/// Streams up to `total` bytes of chunked body after `head`; stops as soon as
/// the server answers or closes.
function streamChunked(port, head, total, chunkSize = MiB) {
  return new Promise((resolve) => {
    const t0 = now();
    const chunks = [];
    let sent = 0;
    let error = null;
    let closed = false;
    let firstByteMs = NaN;
    const sock = net.connect({ host: '127.0.0.1', port });
    const timer = setTimeout(() => sock.destroy(), 120_000);
    const frame = Buffer.concat([Buffer.from(`${chunkSize.toString(16)}\r\n`), Buffer.alloc(chunkSize, 0x20), Buffer.from('\r\n')]);
    sock.on('data', (c) => { if (!chunks.length) firstByteMs = now() - t0; chunks.push(c); });
    sock.on('error', (e) => { error = e.code || e.message; });
    sock.on('close', () => {
      closed = true;
      clearTimeout(timer);
      resolve({ responses: parseResponses(Buffer.concat(chunks)), error, sent, ms: now() - t0, firstByteMs });
    });
    sock.on('connect', async () => {
      sock.write(head);
      sent += head.length;
      while (sent < total && !chunks.length && !closed) {
        const more = sock.write(frame);
        sent += frame.length;
        if (!more) {
          await new Promise((resume) => {
            const go = () => { sock.off('drain', go); sock.off('close', go); sock.off('data', go); resume(); };
            sock.on('drain', go); sock.on('close', go); sock.on('data', go);
          });
        }
      }
      if (!closed) sock.end(chunks.length ? undefined : '0\r\n\r\n');
    });
  });
}

async function sectionMemory() {
  let server = await freshServer('memory');
  const rng = rng32(opts.seed ^ 0x5eed);
  const rows = [];
  let worstPeak = 0;
  let failures = 0;

  const tiffBomb = (() => {
    const samples = 1000;
    return tiff([[256, 4, [2000]], [257, 4, [2000]], [258, 3, new Array(samples).fill(8)], [259, 3, [1]], [262, 3, [1]],
      [273, 4, [0]], [277, 3, [samples]], [278, 4, [2000]], [279, 4, [2000 * 2000 * samples]], [284, 3, [1]],
      [338, 3, new Array(samples - 1).fill(0)]], Buffer.alloc(1024, 0x80));
  })();
  const bigPng = greyPng(60000, 60000, null, 60001 * 4);
  const controlPoints = (count, side) => {
    const rest = [];
    const seen = new Set();
    while (rest.length < count) {
      const p = [Math.floor(rng() * side), Math.floor(rng() * side)];
      if (seen.has(`${p}`)) continue;
      seen.add(`${p}`);
      rest.push(p);
    }
    return { rest, targets: rest.map(([x, y]) => [x + (rng() - 0.5) * 4, y + (rng() - 0.5) * 4]) };
  };
  const warpForm = (side, count, cellSize) => {
    const { rest, targets } = controlPoints(count, side);
    return multipart({ rest: JSON.stringify(rest), targets: JSON.stringify(targets), cell_size: String(cellSize) },
      { image: { filename: 'flat.png', type: 'image/png', content: greyPng(side, side) } });
  };
  const manyVertices = (count) => `{"mesh": {"vertices": [${'[0,0],'.repeat(count - 1)}[0,0]], "triangles": [[0, 1, 2]]}}`;
  const manyObjLines = (count) => `{"obj": "${'v 0 0\\n'.repeat(count)}f 1 2 3\\n"}`;

  // The interpolation's shape: a 141×141 grid (19,881 vertices) and pose B,
  // the grid turned a quarter about its centre.
  let sharedShape = null;   // { server, pid, id }: made once per server process
  const interpolationShape = async (srv) => {
    if (sharedShape?.server === srv && sharedShape.pid === srv.pid) return sharedShape.id;
    const grid = gridMesh(141, 141, 0.01);
    const created = await request(srv.port, 'POST', '/v1/shapes', { body: { name: 'grid141', mesh: grid } });
    const id = parseJson(created)?.id;
    const turned = grid.vertices.map(([x, y]) => [1.4 - y, x]);
    const pose = await request(srv.port, 'POST', `/v1/shapes/${id}/poses`, { body: { name: 'B', vertices: turned } });
    if (!id || (pose.status !== 200 && pose.status !== 201)) throw new Error(`cannot set up the interpolation: ${describe(created)}, ${describe(pose)}`);
    sharedShape = { server: srv, pid: srv.pid, id };
    return id;
  };
  const frames1000 = Array.from({ length: 1000 }, (_, i) => i / 999);
  const interpolate = (accept) => async (srv, id) => {
    const data = requestBytes(srv.port, 'POST', `/v1/shapes/${id}/interpolate`,
      { body: { from: 'rest', to: { pose: 'B' }, t: frames1000, method: 'arap' }, type: 'application/json', headers: accept ? { Accept: accept } : {} });
    return { bytes: data.length, x: await rawExchange(srv.port, data, { timeout: 120_000 }) };
  };
  const raw = (method, target, body, type, headers = {}) => async (srv) => {
    const data = requestBytes(srv.port, method, target, { body, type, headers });
    return { bytes: data.length, x: await rawExchange(srv.port, data, { timeout: 120_000 }) };
  };

  const cases = [
    { name: 'TIFF of 2000×2000 px × 1000 samples, as image/png', send: raw('POST', '/v1/shapes', tiffBomb, 'image/png') },
    { name: 'the same TIFF to /v1/warp', send: raw('POST', `/v1/warp?rest=${encodeURIComponent('[[1,1],[9,9]]')}&targets=${encodeURIComponent('[[2,1],[9,9]]')}`, tiffBomb, 'image/png') },
    { name: 'PNG declaring 60000×60000', send: raw('POST', '/v1/shapes', bigPng, 'image/png') },
    { name: 'PNG declaring 60000×60000 to /v1/warp', send: raw('POST', `/v1/warp?rest=${encodeURIComponent('[[1,1],[9,9]]')}&targets=${encodeURIComponent('[[2,1],[9,9]]')}`, bigPng, 'image/png') },
    {
      name: '1 GiB chunked body to POST /v1/shapes',
      send: async (srv) => {
        const head = Buffer.from(`POST /v1/shapes HTTP/1.1\r\nHost: 127.0.0.1:${srv.port}\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n`);
        const x = await streamChunked(srv.port, head, 1024 * MiB, 4 * MiB);
        return { bytes: x.sent, bytesNote: `${fmtBytes(x.sent)} sent of 1 GiB`, x };
      },
    },
    {
      name: '125,000 header lines',
      send: async (srv) => {
        const lines = Array.from({ length: 125_000 }, (_, i) => `X-Pad-${i}: ${i}\r\n`).join('');
        const data = Buffer.from(`GET /v1/shapes HTTP/1.1\r\nHost: 127.0.0.1:${srv.port}\r\n${lines}\r\n`);
        return { bytes: data.length, x: await rawExchange(srv.port, data, { timeout: 60_000 }) };
      },
    },
    { name: 'JSON mesh of 1,000,000 vertices [0,0]', send: raw('POST', '/v1/shapes', manyVertices(1_000_000), 'application/json') },
    { name: 'OBJ of 1,000,000 lines "v 0 0"', send: raw('POST', '/v1/shapes', manyObjLines(1_000_000), 'application/json') },
    { name: 'interpolate 1,000 frames, 19,881 vertices, JSON', prepare: interpolationShape, send: interpolate(null) },
    // Seconds each (a mesh at the vertex limit is parsed whole; the frames
    // are computed before a binary answer is sent or a picture found too
    // large), so only the full run has them.
    ...(opts.quick ? [] : [
      { name: 'JSON mesh of 2,000,001 vertices [0,0]', send: raw('POST', '/v1/shapes', manyVertices(2_000_001), 'application/json') },
      { name: 'interpolate 1,000 frames, 19,881 vertices, binary', prepare: interpolationShape, send: interpolate('application/octet-stream') },
      { name: 'interpolate 1,000 frames, 19,881 vertices, GIF', prepare: interpolationShape, send: interpolate('image/gif') },
      { name: 'interpolate 1,000 frames, 19,881 vertices, PNG strip', prepare: interpolationShape, send: interpolate('image/png') },
    ]),
    {
      name: 'warp, 1,001 points, cell 1, 4000×4000 px',
      send: async (srv) => {
        const form = warpForm(4000, 1001, 1);
        return raw('POST', '/v1/warp', form.body, form.type)(srv);
      },
    },
    {
      name: 'warp, 1,000 points, cell 1, 4000×4000 px',
      send: async (srv) => {
        const form = warpForm(4000, 1000, 1);
        return raw('POST', '/v1/warp', form.body, form.type)(srv);
      },
    },
    {
      name: `warp, 1,000 points, cell 1, ${P.warpSide}×${P.warpSide} px`,
      send: async (srv) => {
        const form = warpForm(P.warpSide, 1000, 1);
        return raw('POST', '/v1/warp', form.body, form.type)(srv);
      },
    },
  ];

  for (const c of cases) {
    if (!server.alive) server = await server.start();
    let context;
    try {
      context = c.prepare ? await c.prepare(server) : undefined;
    } catch (e) {
      rows.push({ case: c.name, request: '', status: `FAIL: ${e.message}`, time: '', peak: '', alive: '' });
      failures++;
      continue;
    }
    const before = server.memory().rss;
    resetPeak(server.pid);
    const t0 = now();
    const { bytes, bytesNote, x } = await c.send(server, context);
    const answer = firstAnswer(x);
    const ms = Number.isFinite(answer.ms) ? answer.ms : now() - t0;
    await sleep(100);
    let peak = NaN;
    try {
      peak = server.memory().hwm - before;
    } catch { /* gone */ }
    const alive = await server.healthy();
    const statusOk = answer.status >= 200 && answer.status < 500;
    const peakOk = Number.isFinite(peak) && peak < 1024;
    if (!statusOk || !peakOk || !alive) failures++;
    if (Number.isFinite(peak)) worstPeak = Math.max(worstPeak, peak);
    rows.push({
      case: c.name,
      request: bytesNote ?? fmtBytes(bytes),
      status: `${describe(answer)}${statusOk ? '' : ' FAIL'}`,
      time: fmtMs(ms),
      'peak above resident': `${fmtMiB(peak)}${peakOk ? '' : ' FAIL'}`,
      alive: alive ? 'yes' : 'NO',
    });
    if (!opts.quick) progress(`memory: ${c.name}`);
  }
  const stopped = server.alive ? await server.stop() : server.exit;
  printTable('4. Memory per request: peak resident size (VmHWM, reset before each) above the resident size before',
    ['case', 'request', 'status', 'time', 'peak above resident', 'alive'], rows);
  goal(4, 'every hostile request: peak < 1024 MiB, 2xx/4xx, server alive', failures === 0 && stopped?.code === 0,
    `worst peak ${fmtMiB(worstPeak)}; ${failures} of ${cases.length} cases failed`);
}

// ------------------------------------------------------------------ 5. memory returned

async function sectionMemoryReturned() {
  const server = await freshServer('return');
  await sleep(1000);
  const start = server.memory().rss;
  const rng = rng32(opts.seed ^ 0xface);
  const body = JSON.stringify({ name: 'grid280', mesh: gridMesh(280, 280, 0.01234567, rng) });
  const t0 = now();
  const statuses = [];
  let peak = start;
  for (let i = 0; i < P.uploads; i++) {
    const created = await request(server.port, 'POST', '/v1/shapes', { body });
    const id = parseJson(created)?.id;
    statuses.push(created.status || created.error);
    if (id) statuses.push((await request(server.port, 'DELETE', `/v1/shapes/${id}`)).status);
    peak = Math.max(peak, server.memory().hwm);
  }
  const uploadMs = now() - t0;
  const after = server.memory().rss;
  await sleep(5000);
  const later = server.memory().rss;
  const alive = await server.healthy();
  const stopped = await server.stop();
  const allOk = statuses.every((s) => s === 201 || s === 204);
  const rows = [
    { case: 'resident at start', count: '', result: fmtMiB(start), time: '' },
    { case: `after ${P.uploads} uploads of a ${fmtBytes(body.length)} mesh, each deleted`, count: `${statuses.length} (${tally(statuses)})`, result: `${fmtMiB(after)} (peak ${fmtMiB(peak)})`, time: fmtMs(uploadMs) },
    { case: '5 s later', count: '', result: `${fmtMiB(later)} (start + ${fmtMiB(later - start)})`, time: '' },
  ];
  printTable(`5. Memory returned (MALLOC_ARENA_MAX ${process.env.MALLOC_ARENA_MAX ?? 'unset'})`, ['case', 'count', 'result', 'time'], rows);
  goal(5, 'resident 5 s after the deletes <= start + 128 MiB', allOk && later <= start + 128 && alive && stopped.code === 0,
    `start ${fmtMiB(start)}, after ${fmtMiB(after)}, 5 s later ${fmtMiB(later)}`);
}

// ------------------------------------------------------------------ 6. mutations

const TOKENS = ['\r\n', '\r\n\r\n', '\n', '\r', ' ', '\t', ':', ';', ',', '0', '-1', '65536', '4294967296',
  '99999999999999999999', '1e308', '-1e308', '1e-320', 'NaN', 'null', 'true', '"', '\\', '\\u0000', '[', ']',
  '{', '}', '[[', ']]', '\0', '%', '%00', '%ff', '/..', '?', '&', '=', 'chunked', 'Transfer-Encoding: chunked\r\n',
  'Content-Length: 0\r\n', 'Content-Length: 99999999\r\n', 'Expect: 100-continue\r\n', 'Host: x\r\n',
  '\xff\xfe', '\xc3\x28', 'HTTP/1.0', '0\r\n\r\n', 'ffffffffffffffff\r\n'].map((s) => Buffer.from(s, 'latin1'));

/// 1–3 random edits of `req`, each in its head or its body; half the time
/// the Content-Length is made to match the body again, so that the body's
/// own parser sees the damage.
function mutate(req, rng) {
  let buf = req;
  const edits = [];
  const count = 1 + Math.floor(rng() * 3);
  const int = (n) => Math.floor(rng() * n);
  for (let k = 0; k < count; k++) {
    const headEnd = buf.indexOf('\r\n\r\n');
    const split = headEnd < 0 ? buf.length : headEnd + 4;
    const inBody = split < buf.length && rng() < 0.5;
    const lo = inBody ? split : 0;
    const hi = inBody ? buf.length : split;
    const pos = lo + int(Math.max(1, hi - lo));
    const roll = rng();
    let op;
    if (roll < 0.22) {
      op = 'flip';
      buf = Buffer.from(buf);
      if (pos < buf.length) buf[pos] ^= 1 << int(8);
    } else if (roll < 0.35) {
      op = 'set';
      buf = Buffer.from(buf);
      if (pos < buf.length) buf[pos] = int(256);
    } else if (roll < 0.6) {
      op = 'insert';
      const token = rng() < 0.3 ? Buffer.from([int(256)]) : TOKENS[int(TOKENS.length)];
      buf = Buffer.concat([buf.subarray(0, pos), token, buf.subarray(pos)]);
    } else if (roll < 0.78) {
      op = 'delete';
      buf = Buffer.concat([buf.subarray(0, pos), buf.subarray(Math.min(buf.length, pos + 1 + int(16)))]);
    } else if (roll < 0.93) {
      op = 'duplicate';
      const piece = buf.subarray(pos, Math.min(buf.length, pos + 1 + int(64)));
      buf = Buffer.concat([buf.subarray(0, pos), piece, piece, buf.subarray(pos + piece.length)]);
    } else {
      op = 'truncate';
      buf = buf.subarray(0, pos);
    }
    edits.push(`${op}@${inBody ? 'body' : 'head'}:${pos}`);
  }
  if (rng() < 0.5) {
    const headEnd = buf.indexOf('\r\n\r\n');
    if (headEnd >= 0) {
      const head = buf.subarray(0, headEnd).toString('latin1');
      const fixed = head.replace(/(\r\ncontent-length:[ \t]*)\d+/i, (_, name) => `${name}${buf.length - headEnd - 4}`);
      if (fixed !== head) {
        buf = Buffer.concat([Buffer.from(fixed, 'latin1'), buf.subarray(headEnd)]);
        edits.push('length fixed');
      }
    }
  }
  return { buf, edits };
}

/// The valid requests that are mutated, one per route (and a few forms of
/// the same route), against session `s1` (pinned, with handles and pose A)
/// and `s2` (to delete).
function seedRequests(port, s1, s2) {
  const json = (method, target, body, headers) => requestBytes(port, method, target, { body, type: 'application/json', headers });
  const png = greyPng(48, 48, squareShade(48));
  const tif = greyTiff(32, 32, squareShade(32));
  const form = multipart({ density: 'coarse', name: 'form' }, { image: { filename: 'square.png', type: 'image/png', content: png } });
  const warpForm = multipart({ rest: '[[12,12],[36,12],[24,36]]', targets: '[[14,10],[36,12],[24,38]]' },
    { image: { filename: 'square.png', type: 'image/png', content: png } });
  const targets = Buffer.alloc(64);
  STRIP_DRAG.targets.flat().forEach((v, i) => targets.writeDoubleLE(v, i * 8));
  const q = (s) => encodeURIComponent(s);
  return [
    ['create (JSON mesh)', json('POST', '/v1/shapes', { name: 'strip', mesh: STRIP })],
    ['create (JSON mesh, chunked)', requestBytes(port, 'POST', '/v1/shapes', { body: { name: 'strip', mesh: STRIP }, type: 'application/json', chunked: true })],
    ['create (OBJ)', json('POST', '/v1/shapes', { obj: 'v 0 0\nv 1 0\nv 1 1\nv 0 1\nf 1 2 3\nf 1 3 4\n' })],
    ['create (OFF)', json('POST', '/v1/shapes', { off: 'OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n' })],
    ['create (PNG)', requestBytes(port, 'POST', '/v1/shapes?name=square&density=coarse', { body: png, type: 'image/png' })],
    ['create (TIFF)', requestBytes(port, 'POST', '/v1/shapes?density=coarse', { body: tif, type: 'image/tiff' })],
    ['create (form)', requestBytes(port, 'POST', '/v1/shapes', { body: form.body, type: form.type })],
    ['get shape', requestBytes(port, 'GET', `/v1/shapes/${s1}`)],
    ['list shapes', requestBytes(port, 'GET', '/v1/shapes')],
    ['sample', requestBytes(port, 'GET', '/v1/sample')],
    ['pins', json('PUT', `/v1/shapes/${s1}/pins`, { pins: [{ vertex: 0 }, { vertex: 4 }, { point: [2.9, 0.1] }, { vertex: 7 }] })],
    ['deform arap', json('POST', `/v1/shapes/${s1}/deform`, STRIP_DRAG)],
    ['deform arap (options)', json('POST', `/v1/shapes/${s1}/deform`, { ...STRIP_DRAG, tolerance: 1e-6, energy_type: 'spokes', acceleration: 'anderson' })],
    ['deform binary', requestBytes(port, 'POST', `/v1/shapes/${s1}/deform?method=arap&iterations=5`, { body: targets, type: 'application/octet-stream', headers: { Accept: 'application/octet-stream' } })],
    ['deform tps', json('POST', `/v1/shapes/${s1}/deform`, { method: 'tps', targets: STRIP_DRAG.targets, regularization: 0.1 })],
    ['deform mls', json('POST', `/v1/shapes/${s1}/deform`, { method: 'mls-similarity', targets: STRIP_DRAG.targets, alpha: 1.5 })],
    ['handles', json('PUT', `/v1/shapes/${s1}/handles`, { handles: [{ type: 'point', vertex: 0 }, { type: 'bone', from: [1.5, 0.5], to: [2.9, 0.5] }] })],
    ['deform lbs', json('POST', `/v1/shapes/${s1}/deform`, { method: 'lbs', transforms: [[[1, 0, 0], [0, 1, 0]], { rotate: 30, scale: 1, translate: [0.1, 0] }] })],
    ['weights', requestBytes(port, 'GET', `/v1/shapes/${s1}/weights`)],
    ['weights heat map', requestBytes(port, 'GET', `/v1/shapes/${s1}/weights/0.png?width=64&y_up=0`)],
    ['store pose', json('POST', `/v1/shapes/${s1}/poses`, { name: 'B' })],
    ['store pose (vertices)', json('POST', `/v1/shapes/${s1}/poses`, { name: 'C', vertices: STRIP.vertices.map(([x, y]) => [x, y + 0.5]) })],
    ['list poses', requestBytes(port, 'GET', `/v1/shapes/${s1}/poses`)],
    ['get pose', requestBytes(port, 'GET', `/v1/shapes/${s1}/poses/A`)],
    ['delete pose', requestBytes(port, 'DELETE', `/v1/shapes/${s1}/poses/B`)],
    ['interpolate', json('POST', `/v1/shapes/${s1}/interpolate`, { from: 'rest', to: { pose: 'A' }, t: [0, 0.5, 1], method: 'arap' })],
    ['interpolate (GIF)', json('POST', `/v1/shapes/${s1}/interpolate`, { from: 'rest', to: 'current', t: [0, 1], frame_width: 32, fps: 4 }, { Accept: 'image/gif' })],
    ['render', json('POST', `/v1/shapes/${s1}/render`, { width: 64, viewport: 'fit', background: '#ffffff', wireframe: true, pins: true })],
    ['render.png', requestBytes(port, 'GET', `/v1/shapes/${s1}/render.png?width=64&background=ffffff&box=${q('[0,0,3,1]')}`)],
    ['warp', requestBytes(port, 'POST', `/v1/warp?rest=${q('[[12,12],[36,12],[24,36]]')}&targets=${q('[[14,10],[36,12],[24,38]]')}&variant=similarity&cell_size=4`, { body: png, type: 'image/png' })],
    ['warp (form)', requestBytes(port, 'POST', '/v1/warp', { body: warpForm.body, type: warpForm.type })],
    ['delete shape', requestBytes(port, 'DELETE', `/v1/shapes/${s2}`)],
    ['healthz', requestBytes(port, 'GET', '/healthz')],
    ['metrics', requestBytes(port, 'GET', '/metrics')],
    ['openapi', requestBytes(port, 'GET', '/v1/openapi.json')],
    ['schema', requestBytes(port, 'GET', '/v1/schemas/mesh.json')],
  ];
}

async function sectionMutations() {
  let server = await freshServer('mutate');
  const rng = rng32(opts.seed);
  const counts = { '2xx': 0, '3xx': 0, '4xx': 0, '5xx': 0, '501/505': 0, '503/507': 0, 'no answer': 0, reset: 0, timeout: 0 };
  const failures = [];     // 5xx that are failures
  let protocolExample = null;   // a 501/505, for the record
  const crashes = [];
  const byRoute = new Map();
  let ctx = null;
  let seeds = [];

  // Puts the sessions back as the seeds expect them (mutations change pins,
  // handles and poses, and may delete the second shape).
  const restore = async () => {
    const port = server.port;
    if (!ctx || (await request(port, 'GET', `/v1/shapes/${ctx.s1}`)).status !== 200) {
      const s1 = parseJson(await request(port, 'POST', '/v1/shapes', { body: { name: 'strip', mesh: STRIP } }))?.id;
      ctx = { ...ctx, s1 };
    }
    if (!ctx.s2 || (await request(port, 'GET', `/v1/shapes/${ctx.s2}`)).status !== 200)
      ctx.s2 = parseJson(await request(port, 'POST', '/v1/shapes', { body: { name: 'doomed', mesh: STRIP } }))?.id;
    const steps = [
      await request(port, 'PUT', `/v1/shapes/${ctx.s1}/pins`, { body: STRIP_PINS }),
      await request(port, 'POST', `/v1/shapes/${ctx.s1}/deform`, { body: STRIP_DRAG }),
      await request(port, 'POST', `/v1/shapes/${ctx.s1}/poses`, { body: { name: 'A' } }),
      await request(port, 'POST', `/v1/shapes/${ctx.s1}/poses`, { body: { name: 'B' } }),
      await request(port, 'PUT', `/v1/shapes/${ctx.s1}/handles`, { body: { handles: [{ type: 'point', vertex: 0 }, { type: 'bone', from: [1.5, 0.5], to: [2.9, 0.5] }] } }),
    ];
    const bad = steps.find((r) => r.status !== 200 && r.status !== 201);
    if (bad) throw new Error(`cannot restore the mutation sessions: ${describe(bad)}`);
    seeds = seedRequests(port, ctx.s1, ctx.s2);
  };
  await restore();
  // Every seed must be valid before it is mutated.
  const invalid = [];
  for (const [name, data] of seeds) {
    const a = firstAnswer(await rawExchange(server.port, data));
    if (a.status < 200 || a.status >= 300) invalid.push(`${name}: ${describe(a)}`);
  }
  if (invalid.length) throw new Error(`seed requests that are not valid: ${invalid.join('; ')}`);
  await restore();

  const classify = (x) => {
    const answers = x.responses.filter((r) => r.status > 0);
    if (!answers.length) return x.timedOut ? 'timeout' : x.error === 'ECONNRESET' ? 'reset' : 'no answer';
    const worst = answers.find((r) => r.status >= 500) ?? answers[0];
    const s = worst.status;
    if (s >= 500) {
      let code = null;
      try { code = JSON.parse(worst.body.toString()).error?.code; } catch { /* not JSON */ }
      if (s === 501 || s === 505) return '501/505';
      if ((s === 503 && ['overloaded', 'storage_unavailable', 'shutting_down'].includes(code)) || s === 507) return '503/507';
      return '5xx';
    }
    return `${Math.floor(s / 100)}xx`;
  };

  const t0 = now();
  const batch = 100;
  const concurrency = 4;
  for (let done = 0; done < P.mutations;) {
    const n = Math.min(batch, P.mutations - done);
    const jobs = [];
    for (let i = 0; i < n; i++) {
      const [name, data] = seeds[Math.floor(rng() * seeds.length)];
      jobs.push({ index: done + i, name, ...mutate(data, rng) });
    }
    let next = 0;
    const port = server.port;
    await Promise.all(Array.from({ length: concurrency }, async () => {
      while (next < jobs.length) {
        const job = jobs[next++];
        const x = await rawExchange(port, job.buf, { timeout: 10_000 });
        const kind = classify(x);
        counts[kind]++;
        const route = byRoute.get(job.name) ?? {};
        route[kind] = (route[kind] ?? 0) + 1;
        byRoute.set(job.name, route);
        if (kind === '5xx' || kind === '501/505') {
          const file = `${workDir}/mutation-${job.index}.http`;
          fs.writeFileSync(file, job.buf);
          if (kind === '5xx') failures.push({ job, status: x.responses.map((r) => r.status).join(','), body: x.responses.find((r) => r.status >= 500)?.body?.toString().slice(0, 200), file });
          else protocolExample ??= `${job.name} (${job.edits.join(', ')}) → ${x.responses.map((r) => r.status).join(',')}, saved as ${file}`;
        }
      }
    }));
    done += n;
    if (!server.alive) {
      crashes.push({ after: done, exit: server.exit, last: jobs.slice(-concurrency * 2).map((j) => `${j.name} (${j.edits.join(', ')})`) });
      jobs.forEach((j) => fs.writeFileSync(`${workDir}/crash-batch-${done}-${j.index}.http`, j.buf));
      server = await server.start();
      ctx = null;
    }
    await restore();
    if (!opts.quick && done % 500 === 0) progress(`mutations ${done}/${P.mutations}: ${Object.entries(counts).filter(([, v]) => v).map(([k, v]) => `${k} ${v}`).join(', ')}`);
  }
  const ms = now() - t0;
  const alive = await server.healthy();
  const stopped = await server.stop();

  const kinds = ['2xx', '3xx', '4xx', '5xx', '501/505', '503/507', 'no answer', 'reset', 'timeout'];
  const rows = [...byRoute.entries()].sort((a, b) => a[0].localeCompare(b[0])).map(([name, route]) => ({
    route: name,
    count: kinds.reduce((sum, k) => sum + (route[k] ?? 0), 0),
    ...Object.fromEntries(kinds.map((k) => [k, route[k] ?? 0])),
  }));
  rows.push({ route: 'all', count: P.mutations, ...Object.fromEntries(kinds.map((k) => [k, counts[k]])) });
  printTable(`6. Mutations: ${P.mutations} mutated requests (seed ${opts.seed}), each on its own connection, 10 s timeout; ${fmtMs(ms)}`,
    ['route', 'count', ...kinds], rows);
  if (protocolExample) console.log(`\n501/505 are RFC 9112's answers to an unknown transfer coding or HTTP major version, not failures; e.g. ${protocolExample}`);
  for (const f of failures.slice(0, 10)) console.log(`5xx: ${f.job.name} (${f.job.edits.join(', ')}) → ${f.status} ${f.body ?? ''}; saved as ${f.file}`);
  for (const c of crashes) console.log(`crash after ${c.after} mutations (exit ${c.exit?.signal ?? c.exit?.code}); the last requests: ${c.last.join('; ')}`);
  goal(6, '0 crashes and 0 5xx under mutations (501/505 and overload/storage 503/507 counted apart)', failures.length === 0 && crashes.length === 0 && alive && stopped.code === 0,
    `${counts['5xx']} 5xx, ${crashes.length} crashes in ${P.mutations} (503/507: ${counts['503/507']}, 501/505: ${counts['501/505']}); alive at the end: ${alive ? 'yes' : 'no'}`);
}

// ------------------------------------------------------------------ main

const SECTIONS = [
  [1, 'resurrected deletes', sectionResurrection],
  [2, 'destroyed sessions', sectionDestroyed],
  [3, 'slow clients', sectionSlowClients],
  [4, 'memory per request', sectionMemory],
  [5, 'memory returned', sectionMemoryReturned],
  [6, 'mutations', sectionMutations],
];

async function main() {
  const started = now();
  const version = spawnSync(opts.server, ['--help'], { encoding: 'utf8' });
  console.log('deform-server black-box audit');
  console.log(`processor: ${processorName()} (${os.cpus().length} logical CPUs), ${(os.totalmem() / 1024 ** 3).toFixed(0)} GiB, Linux ${os.release()}`);
  console.log(`node ${process.version}; mode ${P.mode}; seed ${opts.seed}; server ${opts.server} --threads ${opts.threads}${version.status === 0 ? '' : ' (--help failed)'}`);
  for (const [number, name, run] of SECTIONS) {
    if (opts.only && !opts.only.has(number)) continue;
    const t0 = now();
    try {
      await run();
    } catch (e) {
      console.log(`\n${number}. ${name}: could not run: ${e.stack ?? e}`);
      goal(number, `${name} ran`, false, String(e.message ?? e));
    }
    // A section that failed half-way may leave its server running.
    for (const server of [...liveServers]) await server.stop();
    if (!opts.quick) progress(`section ${number} took ${fmtMs(now() - t0)}`);
  }
  goal(0, 'no unexpected exit of the server', unexpectedExits.length === 0,
    unexpectedExits.length ? unexpectedExits.map((u) => `${u.label}: ${u.exit.signal ?? u.exit.code}: ${u.tail.slice(-3).join(' | ')}`).join('; ') : `${serverStarts} starts, each stopped by SIGTERM`);

  console.log('\nSummary\n');
  for (const g of goals) console.log(`${g.pass ? 'PASS' : 'FAIL'}  ${g.section ? `${g.section}. ` : ''}${g.text}: ${g.detail}`);
  const failed = goals.filter((g) => !g.pass).length;
  console.log(`\n${failed ? `${failed} goal(s) missed` : 'all goals met'} in ${fmtMs(now() - started)}`);
  if (failed || opts.keep) console.log(`data directories and server logs kept in ${workDir}`);
  else fs.rmSync(workDir, { recursive: true, force: true });
  process.exitCode = failed ? 1 : 0;
}

const killServers = () => { for (const server of liveServers) server.child.kill('SIGKILL'); };
for (const signal of ['SIGINT', 'SIGTERM']) {
  process.on(signal, () => {
    killServers();
    console.error(`audit: ${signal}; data directories and server logs kept in ${workDir}`);
    process.exit(2);
  });
}

main().catch((e) => {
  killServers();
  console.error(`audit: ${e.stack ?? e}`);
  console.error(`data directories and server logs kept in ${workDir}`);
  process.exit(2);
});
