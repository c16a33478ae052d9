#!/usr/bin/env node
// Records the server's wire format: a fixed list of requests replayed in
// order against a deform-server started for the purpose, one file per
// exchange, with only what is volatile normalized, so that recordings of two
// builds can be compared.
//
//   node scripts/wire-record.mjs --server build/server/deform-server --out DIR
//   node scripts/wire-record.mjs --compare DIR_A DIR_B
//
// Each file NNN-<method>-<route>.txt holds the request (method, path, the
// headers sent, the body or its hash) and the answer: the status line, every
// header sorted by name, and the body. JSON bodies are printed with sorted
// keys and every number and string exactly as sent (a "json:" line says
// whether the text was compact with sorted keys, which with the printed
// tokens fixes its bytes); binary bodies as length and sha256, pictures also
// with their size. What changes from run to run is replaced:
//
// - shape and job ids by S1, S2, ... and J1, ... in order of first
//   appearance (bodies, paths, Location), the port by <port>, the data
//   directories by <data-dir>;
// - wall times by "<ms>": members of timing_ms, members named milliseconds
//   or *_ms, and the X-*-Ms headers; a time of exactly 0 (nothing was
//   computed) is kept. Content-Length is then "<n>", as the times' digits vary;
// - creation and modification times, should an answer carry any, by
//   "<time>"; the progress of a failed job (where it was cancelled) by
//   "<progress>". Running jobs are polled until they end, and only the last
//   poll is recorded.
//
// Everything else, floating-point results included, is compared exactly.
// GET /metrics is recorded last in zzz-metrics.txt with every sample value
// as "<v>"; --compare reports a difference there without failing.
//
// Node 20, built-in modules only. --compare exits 1 when any other file
// differs (or is missing on one side).

import { spawn } from "node:child_process";
import crypto from "node:crypto";
import fs from "node:fs";
import net from "node:net";
import os from "node:os";
import path from "node:path";
import zlib from "node:zlib";

const METRICS_FILE = "zzz-metrics.txt";
const RECORD_FILE = /^\d{3}-.+\.txt$/;
const API_KEY = "wire-record-key-0123456789";
const ALLOWED_ORIGIN = "http://app.example";

// ---------------------------------------------------------------- helpers

const sha256 = (data) => crypto.createHash("sha256").update(data).digest("hex");
const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
/// A header's value (by name in lower case) from a list of [name, value], or "".
const headerIn = (headers, name) => (headers.find(([n]) => n.toLowerCase() === name) ?? [])[1] ?? "";
const headerOf = (response, name) => headerIn(response.headers, name);

function fail(message) {
  process.stderr.write(`wire-record: ${message}\n`);
  process.exit(2);
}

// ---------------------------------------------------------------- pictures

const CRC_TABLE = (() => {
  const table = new Uint32Array(256);
  for (let n = 0; n < 256; ++n) {
    let c = n;
    for (let k = 0; k < 8; ++k) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    table[n] = c >>> 0;
  }
  return table;
})();

function crc32(bytes) {
  let c = 0xffffffff;
  for (const b of bytes) c = CRC_TABLE[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

function pngChunk(type, data) {
  const length = Buffer.alloc(4);
  length.writeUInt32BE(data.length);
  const typed = Buffer.concat([Buffer.from(type, "latin1"), data]);
  const crc = Buffer.alloc(4);
  crc.writeUInt32BE(crc32(typed));
  return Buffer.concat([length, typed, crc]);
}

/// An 8-bit PNG of `width`×`height` pixels, RGBA (channels 4) or RGB (3),
/// whose pixel (x, y) is pixel(x, y) → [r, g, b, a].
function makePng(width, height, channels, pixel) {
  const rows = [];
  for (let y = 0; y < height; ++y) {
    const row = Buffer.alloc(1 + width * channels);  // filter byte 0: none
    for (let x = 0; x < width; ++x) {
      const value = pixel(x, y);
      for (let c = 0; c < channels; ++c) row[1 + x * channels + c] = value[c];
    }
    rows.push(row);
  }
  const header = Buffer.alloc(13);
  header.writeUInt32BE(width, 0);
  header.writeUInt32BE(height, 4);
  header[8] = 8;
  header[9] = channels === 4 ? 6 : 2;
  return Buffer.concat([
    Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]),
    pngChunk("IHDR", header),
    pngChunk("IDAT", zlib.deflateSync(Buffer.concat(rows), { level: 9 })),
    pngChunk("IEND", Buffer.alloc(0)),
  ]);
}

/// A 48×32 picture: an opaque ellipse with a colour gradient on a
/// transparent background (RGBA), or on white (RGB).
function blobPng(channels) {
  return makePng(48, 32, channels, (x, y) => {
    const dx = (x + 0.5 - 24) / 18, dy = (y + 0.5 - 16) / 10;
    const inside = dx * dx + dy * dy <= 1;
    if (!inside) return channels === 4 ? [0, 0, 0, 0] : [255, 255, 255];
    return [40 + x * 4, 30 + y * 6, 160, 255];
  });
}

/// "WxH" and more from the header bytes of a PNG or GIF, or null.
function pictureInfo(body) {
  if (body.length >= 33 && body.subarray(0, 8).equals(Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a])) &&
      body.toString("latin1", 12, 16) === "IHDR") {
    return `png ${body.readUInt32BE(16)}x${body.readUInt32BE(20)}, bit depth ${body[24]}, colour type ${body[25]}`;
  }
  if (body.length >= 13 && /^GIF8[79]a$/.test(body.toString("latin1", 0, 6))) {
    return `gif ${body.readUInt16LE(6)}x${body.readUInt16LE(8)}, ${gifFrames(body)} frame(s)`;
  }
  return null;
}

function gifFrames(body) {
  let at = 13;
  if (body[10] & 0x80) at += 3 << ((body[10] & 7) + 1);
  let frames = 0;
  const skipBlocks = () => {
    while (at < body.length && body[at] !== 0) at += body[at] + 1;
    at += 1;
  };
  while (at < body.length) {
    const kind = body[at];
    if (kind === 0x3b) break;
    if (kind === 0x21) {
      at += 2;
      skipBlocks();
    } else if (kind === 0x2c) {
      ++frames;
      const packed = body[at + 9];
      at += 10;
      if (packed & 0x80) at += 3 << ((packed & 7) + 1);
      at += 1;  // LZW minimum code size
      skipBlocks();
    } else {
      return `${frames}+ (unreadable block)`;
    }
  }
  return frames;
}

// ---------------------------------------------------------------- HTTP

/// One request on a connection of its own, written byte for byte as given
/// (Host and Content-Length added unless given), and the raw answer.
function exchange(port, request) {
  return new Promise((resolve, reject) => {
    const { method, target, body = null } = request;
    const headers = [...(request.headers ?? [])];
    if (!headers.some(([n]) => n.toLowerCase() === "host")) headers.unshift(["Host", `127.0.0.1:${port}`]);
    if (body !== null && !headers.some(([n]) => n.toLowerCase() === "content-length"))
      headers.push(["Content-Length", String(body.length)]);
    const head = `${method} ${target} HTTP/1.1\r\n` + headers.map(([n, v]) => `${n}: ${v}\r\n`).join("") + "\r\n";
    let data = Buffer.alloc(0);
    let parsed = null;
    let done = false;
    const socket = net.connect({ host: "127.0.0.1", port });
    const timer = setTimeout(() => finish(new Error(`${method} ${target}: no complete answer within 30 s`)), 30000);
    const finish = (error) => {
      if (done) return;
      done = true;
      clearTimeout(timer);
      socket.destroy();
      if (error) reject(error);
      else {
        const body = data.subarray(parsed.headLength, parsed.headLength + parsed.bodyLength);
        resolve({ ...parsed, body, sentHeaders: headers });
      }
    };
    const tryParse = () => {
      if (!parsed) {
        const end = data.indexOf("\r\n\r\n");
        if (end < 0) return;
        const lines = data.toString("latin1", 0, end).split("\r\n");
        const statusLine = lines.shift();
        const status = Number(statusLine.split(" ")[1]);
        // [name, value, the text after the colon as sent]
        const fields = lines.map((line) => {
          const colon = line.indexOf(":");
          return [line.slice(0, colon), line.slice(colon + 1).trim(), line.slice(colon + 1)];
        });
        const length = fields.find(([n]) => n.toLowerCase() === "content-length");
        const bodiless = method === "HEAD" || status < 200 || status === 204 || status === 304;
        parsed = {
          statusLine, status, headers: fields, headLength: end + 4,
          bodyLength: bodiless ? 0 : length ? Number(length[1]) : Infinity,
        };
      }
      if (data.length - parsed.headLength >= parsed.bodyLength) finish();
    };
    socket.on("data", (chunk) => {
      data = Buffer.concat([data, chunk]);
      tryParse();
    });
    socket.on("end", () => {
      if (parsed && parsed.bodyLength === Infinity) {
        parsed.bodyLength = data.length - parsed.headLength;
        finish();
      } else if (!done) {
        finish(new Error(`${method} ${target}: the server closed the connection mid-answer`));
      }
    });
    socket.on("error", (error) => {
      // A server that refuses a body answers before reading it: a write
      // error after a whole answer is not a failure.
      tryParse();
      if (!done) setTimeout(() => finish(new Error(`${method} ${target}: ${error.message}`)), 200);
    });
    socket.write(body === null ? head : Buffer.concat([Buffer.from(head, "latin1"), body]));
  });
}

// ---------------------------------------------------------------- servers

async function startServer(binary, extraArgs, label) {
  const dataDir = fs.mkdtempSync(path.join(os.tmpdir(), "wire-record-"));
  const env = Object.fromEntries(Object.entries(process.env).filter(([k]) => !k.startsWith("DEFORM_")));
  const child = spawn(binary, ["--host", "127.0.0.1", "--port", "0", "--data-dir", dataDir, "--threads", "2", ...extraArgs],
                      { env, stdio: ["ignore", "pipe", "pipe"] });
  let output = "";
  const listening = new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error(`${label} server did not start within 20 s:\n${output}`)), 20000);
    const onData = (chunk) => {
      output += chunk;
      const match = /deform-server listening on http:\/\/127\.0\.0\.1:(\d+)\//.exec(output);
      if (match) {
        clearTimeout(timer);
        resolve(Number(match[1]));
      }
    };
    child.stdout.on("data", onData);
    child.stderr.on("data", onData);
    child.on("exit", (code) => {
      clearTimeout(timer);
      reject(new Error(`${label} server exited (${code}) before listening:\n${output}`));
    });
  });
  let port;
  try {
    port = await listening;
  } catch (error) {
    child.kill("SIGKILL");
    fs.rmSync(dataDir, { recursive: true, force: true });
    throw error;
  }
  child.stdout.resume();
  child.stderr.resume();
  const stop = async () => {
    if (child.exitCode === null && child.signalCode === null) {
      const exited = new Promise((resolve) => child.once("exit", (code, signal) => resolve(code ?? signal)));
      child.kill("SIGTERM");
      let timer;
      const timeout = new Promise((resolve) => { timer = setTimeout(() => resolve("timeout"), 10000); });
      const result = await Promise.race([exited, timeout]);
      clearTimeout(timer);
      if (result === "timeout") {
        process.stderr.write(`wire-record: the ${label} server did not stop within 10 s of SIGTERM; killed\n`);
        child.kill("SIGKILL");
        await exited;
      } else if (result !== 0) {
        process.stderr.write(`wire-record: the ${label} server exited with ${result} on SIGTERM:\n${output}\n`);
      }
    } else {
      const status = child.exitCode ?? child.signalCode;
      process.stderr.write(`wire-record: the ${label} server exited early (${status}):\n${output}\n`);
    }
    fs.rmSync(dataDir, { recursive: true, force: true });
  };
  return { port, dataDir, stop, label };
}

// ---------------------------------------------------------------- JSON with raw tokens

/// Parses JSON keeping every token's text and offsets: objects
/// {t: "o", members: [{key, keyRaw, value}]}, arrays {t: "a", items},
/// leaves {t: "s" | "n" | "l", raw, start, end} (strings also `value`).
function parseRawJson(text) {
  let at = 0;
  const ws = () => { while (at < text.length && " \t\r\n".includes(text[at])) ++at; };
  const error = (what) => { throw new Error(`${what} at offset ${at}`); };
  const string = () => {
    const start = at;
    ++at;
    while (at < text.length && text[at] !== '"') at += text[at] === "\\" ? 2 : 1;
    if (at >= text.length) error("unterminated string");
    ++at;
    const raw = text.slice(start, at);
    return { t: "s", raw, value: JSON.parse(raw), start, end: at };
  };
  const value = () => {
    ws();
    const c = text[at];
    if (c === "{") {
      ++at;
      const members = [];
      ws();
      if (text[at] === "}") { ++at; return { t: "o", members }; }
      for (;;) {
        ws();
        if (text[at] !== '"') error("expected a key");
        const key = string();
        ws();
        if (text[at] !== ":") error("expected ':'");
        ++at;
        members.push({ key: key.value, keyRaw: key.raw, value: value() });
        ws();
        if (text[at] === ",") { ++at; continue; }
        if (text[at] === "}") { ++at; return { t: "o", members }; }
        error("expected ',' or '}'");
      }
    }
    if (c === "[") {
      ++at;
      const items = [];
      ws();
      if (text[at] === "]") { ++at; return { t: "a", items }; }
      for (;;) {
        items.push(value());
        ws();
        if (text[at] === ",") { ++at; continue; }
        if (text[at] === "]") { ++at; return { t: "a", items }; }
        error("expected ',' or ']'");
      }
    }
    if (c === '"') return string();
    const match = /^(-?(?:0|[1-9]\d*)(?:\.\d+)?(?:[eE][+-]?\d+)?|true|false|null)/.exec(text.slice(at, at + 400));
    if (!match) error("unexpected character");
    const start = at;
    at += match[0].length;
    return { t: /^[-\d]/.test(match[0]) ? "n" : "l", raw: match[0], start, end: at };
  };
  const root = value();
  ws();
  if (at !== text.length) error("text after the value");
  return root;
}

const TIMING_KEY = /^(timing_ms|milliseconds|elapsed(_ms)?|duration(_ms)?|.+_ms)$/;
const TIME_KEY = /^(created|modified|updated|last_used|last_access|timestamp|mtime|ctime|.+_at)$/;

/// Marks the volatile leaves of a parsed body (leaf.repl) and says whether
/// any was marked whose text varies in length.
function markVolatile(node, key = "", inTiming = false) {
  let varies = false;
  const mark = (leaf, placeholder) => {
    if (leaf.t === "o" || leaf.t === "a") return;
    if (leaf.t === "n" && Number(leaf.raw) === 0 && placeholder === "<ms>") return;
    leaf.repl = placeholder;
    varies = true;
  };
  if (node.t === "o") {
    const status = node.members.find((m) => m.key === "status");
    const isFailedJob = status && status.value.value === "failed" && node.members.some((m) => m.key === "progress");
    for (const m of node.members) {
      const timing = inTiming || TIMING_KEY.test(m.key);
      if (timing && m.value.t === "n") mark(m.value, "<ms>");
      else if (TIME_KEY.test(m.key) && (m.value.t === "n" || m.value.t === "s")) mark(m.value, "<time>");
      else if (isFailedJob && m.key === "progress") mark(m.value, "<progress>");
      else varies = markVolatile(m.value, m.key, timing) || varies;
    }
  } else if (node.t === "a") {
    for (const item of node.items) {
      if (inTiming && item.t === "n") mark(item, "<ms>");
      else varies = markVolatile(item, key, inTiming) || varies;
    }
  }
  return varies;
}

/// Whether `text` is exactly the compact form of `node` with every
/// object's keys in byte order; else where it is not.
function canonicalForm(node, text) {
  let firstUnsorted = null;
  const compact = (n, pointer) => {
    if (n.t === "o") {
      for (let i = 1; i < n.members.length && !firstUnsorted; ++i)
        if (Buffer.compare(Buffer.from(n.members[i - 1].key), Buffer.from(n.members[i].key)) >= 0)
          firstUnsorted = pointer || "/";
      return "{" + n.members.map((m) => m.keyRaw + ":" + compact(m.value, `${pointer}/${m.key}`)).join(",") + "}";
    }
    if (n.t === "a") return "[" + n.items.map((item, i) => compact(item, `${pointer}/${i}`)).join(",") + "]";
    return n.raw;
  };
  const isCompact = compact(node, "") === text;
  if (isCompact && !firstUnsorted) return "compact, keys sorted";
  const order = firstUnsorted ? `keys NOT sorted (first at ${firstUnsorted})` : "keys sorted";
  return `${isCompact ? "compact" : "NOT compact"}, ${order}`;
}

const leafText = (leaf, norm) => leaf.repl ?? norm(leaf.raw);
const isScalar = (n) => n.t !== "o" && n.t !== "a";

/// Sorted keys, two-space indent; short scalar arrays (points, triangles,
/// weight rows) on one line.
function prettyJson(node, norm, indent = "") {
  const inner = indent + "  ";
  if (node.t === "o") {
    if (!node.members.length) return "{}";
    const members = [...node.members].sort((a, b) => Buffer.compare(Buffer.from(a.key), Buffer.from(b.key)));
    const lines = members.map((m) => `${inner}${norm(m.keyRaw)}: ${prettyJson(m.value, norm, inner)}`);
    return "{\n" + lines.join(",\n") + `\n${indent}}`;
  }
  if (node.t === "a") {
    if (!node.items.length) return "[]";
    if (node.items.every(isScalar) && node.items.length <= 8)
      return "[" + node.items.map((item) => leafText(item, norm)).join(", ") + "]";
    return "[\n" + node.items.map((item) => inner + prettyJson(item, norm, inner)).join(",\n") + `\n${indent}]`;
  }
  return leafText(node, norm);
}

/// The body's text with the marked leaves replaced where they stand.
function substituted(text, node) {
  const leaves = [];
  const walk = (n) => {
    if (n.t === "o") n.members.forEach((m) => walk(m.value));
    else if (n.t === "a") n.items.forEach(walk);
    else if (n.repl !== undefined) leaves.push(n);
  };
  walk(node);
  leaves.sort((a, b) => a.start - b.start);
  let out = "", at = 0;
  for (const leaf of leaves) {
    out += text.slice(at, leaf.start) + leaf.repl;
    at = leaf.end;
  }
  return out + text.slice(at);
}

// ---------------------------------------------------------------- recording

const VOLATILE_HEADERS = new Set(["x-timing-ms", "x-solve-ms", "x-precompute-ms", "x-render-ms", "x-warp-ms"]);
const SHAPE_ID = /^[0-9a-f]{32}$/;
const JOB_ID = /^(?:([0-9a-f]{32})-)?([0-9a-f]{32})$/;

class Recorder {
  constructor(outDir) {
    this.outDir = outDir;
    this.count = 0;
    this.shapes = new Map();  // raw id → S<n>
    this.jobs = new Map();    // raw random part → J<n>
    this.ports = new Map();   // port → "<port>", "<port-2>"
    this.dataDirs = new Map();
    this.unexpected = [];
  }

  addServer(server, suffix) {
    this.ports.set(String(server.port), `<port${suffix}>`);
    this.dataDirs.set(server.dataDir, `<data-dir${suffix}>`);
  }

  shape(id) {
    if (SHAPE_ID.test(id) && !this.shapes.has(id)) this.shapes.set(id, `S${this.shapes.size + 1}`);
  }

  job(id) {
    const match = JOB_ID.exec(id);
    if (!match) return;
    if (match[1]) this.shape(match[1]);
    if (!this.jobs.has(match[2])) this.jobs.set(match[2], `J${this.jobs.size + 1}`);
  }

  /// Ids, ports and data directories replaced in any text.
  norm = (text) => {
    let out = String(text).replace(/[0-9a-f]{32}/g, (hex) => this.shapes.get(hex) ?? this.jobs.get(hex) ?? hex);
    for (const [dir, label] of this.dataDirs) out = out.split(dir).join(label);
    for (const [port, label] of this.ports)
      out = out.replace(new RegExp(`(127\\.0\\.0\\.1|localhost):${port}(?!\\d)`, "g"), `$1:${label}`);
    return out;
  };

  /// Learns the ids an answer gives out, in the order they are printed.
  learn(response, json) {
    const walk = (value, key) => {
      if (Array.isArray(value)) value.forEach((v) => walk(v, key));
      else if (value && typeof value === "object")
        for (const k of Object.keys(value).sort()) walk(value[k], k);
      else if (typeof value === "string") {
        if (key === "id" && SHAPE_ID.test(value)) this.shape(value);
        else if (key === "id" || key === "job" || key === "weights_job") this.job(value);
      }
    };
    if (json !== undefined) walk(json, "");
    for (const [name, value] of response.headers) {
      if (name.toLowerCase() !== "location") continue;
      const shape = /^\/v1\/shapes\/([0-9a-f]{32})/.exec(value);
      if (shape) this.shape(shape[1]);
      const job = /^\/v1\/jobs\/(.+)$/.exec(value);
      if (job) this.job(job[1]);
    }
  }

  fileName(method, target, tag) {
    const route = target.split("?")[0].replace(/[0-9a-f]{32}/g, "id").replace(/^\//, "")
      .replace(/\//g, "-").replace(/[^A-Za-z0-9._-]/g, "_") || "root";
    return `${String(++this.count).padStart(3, "0")}-${method}-${route}${tag ? "--" + tag : ""}.txt`;
  }

  describeRequest(server, request, sentHeaders) {
    const lines = [`server: ${server.label}`, `${request.method} ${this.norm(request.target)}`];
    for (const [name, value] of sentHeaders) lines.push(`${name}: ${this.norm(value)}`);
    const body = request.body;
    if (body !== null && body !== undefined) {
      const type = headerIn(sentHeaders, "content-type");
      const printable = (type === "" || /json|text/.test(type)) && body.length <= 2000 && !body.includes(0);
      lines.push(printable ? `body: ${this.norm(body.toString("utf8"))}` : `body: ${body.length} bytes, sha256 ${sha256(body)}`);
    }
    return lines;
  }

  describeResponse(response, { hashText = false } = {}) {
    const type = headerOf(response, "content-type");
    const body = response.body;
    const bodyLines = [];
    let lengthVaries = false;
    if (body.length === 0) {
      bodyLines.push("(empty)");
    } else if (/json/.test(type) && !hashText) {
      const text = body.toString("utf8");
      let node = null;
      try {
        node = parseRawJson(text);
      } catch (e) {
        bodyLines.push(`NOT JSON (${e.message}): ${this.norm(text)}`);
      }
      if (node) {
        lengthVaries = markVolatile(node);
        bodyLines.push(`json: ${canonicalForm(node, text)}`);
        const normalized = sha256(this.norm(substituted(text, node)));
        bodyLines.push(`bytes: ${lengthVaries ? "<n>" : body.length}, normalized sha256 ${normalized}`);
        bodyLines.push(prettyJson(node, this.norm));
      }
    } else {
      bodyLines.push(`${body.length} bytes, sha256 ${sha256(body)}`);
      const picture = pictureInfo(body);
      if (picture) bodyLines.push(picture);
      if (/octet-stream/.test(type)) {
        const dtype = headerOf(response, "x-dtype") || "float64";
        const size = dtype === "float32" ? 4 : 8;
        const values = [];
        for (let i = 0; i < Math.min(6, Math.floor(body.length / size)); ++i)
          values.push(size === 4 ? body.readFloatLE(i * 4) : body.readDoubleLE(i * 8));
        bodyLines.push(`${dtype}: ${body.length / size} values, first ${values.length}: ${values.join(" ")}`);
      }
    }
    const kept = response.headers.filter(([n]) => n.toLowerCase() !== "date");
    const headers = kept
      .map(([n, v, raw = ` ${v}`]) => {
        const lower = n.toLowerCase();
        if (VOLATILE_HEADERS.has(lower) && Number(v) !== 0) return [n, " <ms>"];
        if (lower === "content-length" && lengthVaries)
          return [n, Number(v) === body.length ? " <n> (= body)" : ` <n> (${v}, body ${body.length})`];
        return [n, this.norm(raw)];
      })
      .sort((a, b) => (a[0].toLowerCase() < b[0].toLowerCase() ? -1 : a[0].toLowerCase() > b[0].toLowerCase() ? 1 : 0));
    return [
      response.statusLine,
      ...headers.map(([n, v]) => `${n}:${v}`),
      `(header order as sent: ${kept.map(([n]) => n).join(", ")})`,
      "",
      ...bodyLines,
    ];
  }

  write(name, lines) {
    fs.writeFileSync(path.join(this.outDir, name), lines.join("\n") + "\n");
  }
}

// ---------------------------------------------------------------- the requests

const json = (value) => Buffer.from(JSON.stringify(value));
const JSON_TYPE = ["Content-Type", "application/json"];
const OCTET_ACCEPT = ["Accept", "application/octet-stream"];
const OCTET_TYPE = ["Content-Type", "application/octet-stream"];

function float64s(values) {
  const buffer = Buffer.alloc(values.length * 8);
  values.forEach((v, i) => buffer.writeDoubleLE(v, i * 8));
  return buffer;
}

function float32s(values) {
  const buffer = Buffer.alloc(values.length * 4);
  values.forEach((v, i) => buffer.writeFloatLE(v, i * 4));
  return buffer;
}

/// A grid of nx×ny vertices spaced `step` apart, as {vertices, triangles}.
function grid(nx, ny, step) {
  const vertices = [], triangles = [];
  for (let j = 0; j < ny; ++j) for (let i = 0; i < nx; ++i) vertices.push([i * step, j * step]);
  for (let j = 0; j + 1 < ny; ++j)
    for (let i = 0; i + 1 < nx; ++i) {
      const a = j * nx + i;
      triangles.push([a, a + 1, a + nx + 1], [a, a + nx + 1, a + nx]);
    }
  return { vertices, triangles };
}

function objText({ vertices, triangles }) {
  const faces = triangles.map((t) => `f ${t.map((i) => i + 1).join(" ")}\n`);
  return vertices.map(([x, y]) => `v ${x} ${y}\n`).join("") + faces.join("");
}

function multipart(boundary, parts) {
  const chunks = [];
  for (const part of parts) {
    let head = `--${boundary}\r\nContent-Disposition: form-data; name="${part.name}"`;
    if (part.filename) head += `; filename="${part.filename}"`;
    head += "\r\n";
    if (part.type) head += `Content-Type: ${part.type}\r\n`;
    chunks.push(Buffer.from(head + "\r\n"), Buffer.from(part.content), Buffer.from("\r\n"));
  }
  chunks.push(Buffer.from(`--${boundary}--\r\n`));
  return Buffer.concat(chunks);
}

/// A query string; values other than strings as JSON.
const q = (params) =>
  "?" + Object.entries(params).map(([k, v]) => `${k}=${encodeURIComponent(typeof v === "string" ? v : JSON.stringify(v))}`).join("&");

async function record(binary, outDir) {
  fs.mkdirSync(outDir, { recursive: true });
  for (const name of fs.readdirSync(outDir))
    if (RECORD_FILE.test(name) || name === METRICS_FILE) fs.rmSync(path.join(outDir, name));

  const startTime = Date.now();
  const started = await Promise.allSettled([
    startServer(binary, [], "main"),
    startServer(binary, ["--max-body-mb", "1", "--cors-origins", ALLOWED_ORIGIN, "--api-key", API_KEY], "limits"),
  ]);
  const failed = started.find((s) => s.status === "rejected");
  if (failed) {
    await Promise.all(started.filter((s) => s.status === "fulfilled").map((s) => s.value.stop()));
    throw failed.reason;
  }
  const [main, limits] = started.map((s) => s.value);
  const rec = new Recorder(outDir);
  rec.addServer(main, "");
  rec.addServer(limits, "-2");
  try {
    await scenario(rec, main, limits);
  } finally {
    await Promise.all([main.stop(), limits.stop()]);
  }
  const seconds = ((Date.now() - startTime) / 1000).toFixed(1);
  process.stdout.write(`wire-record: ${rec.count} exchanges and ${METRICS_FILE} in ${outDir} (${seconds} s)\n`);
  if (rec.unexpected.length) {
    process.stderr.write(`wire-record: ${rec.unexpected.length} answer(s) with another status than the list expects:\n`);
    for (const line of rec.unexpected) process.stderr.write(`  ${line}\n`);
  }
}

async function scenario(rec, main, limits) {
  /// Sends one request, records it, learns the ids it gives out and returns
  /// the answer with its parsed JSON body (if any). A job is polled until
  /// it is no longer running, and only that last answer is recorded.
  const ex = async (tag, expect, request, { server = main, hashText = false, pollJob = false } = {}) => {
    const req = { headers: [], body: null, ...request };
    let response = await exchange(server.port, req);
    const running = () => response.status === 200 && /"status":"running"/.test(response.body.toString());
    for (const deadline = Date.now() + 30000; pollJob && running() && Date.now() < deadline;) {
      await sleep(25);
      response = await exchange(server.port, req);
    }
    let body;
    if (/json/.test(headerOf(response, "content-type")) && !hashText) {
      try { body = JSON.parse(response.body.toString("utf8")); } catch { body = undefined; }
    }
    // The documents' examples hold ids of no session.
    if (!/^\/v1\/(openapi\.json|schemas\/)/.test(req.target)) rec.learn(response, body);
    const name = rec.fileName(req.method, req.target, tag);
    rec.write(name, [
      "=== request",
      ...rec.describeRequest(server, req, response.sentHeaders),
      "=== response",
      ...rec.describeResponse(response, { hashText }),
    ]);
    if (expect !== undefined && response.status !== expect)
      rec.unexpected.push(`${name}: ${response.status}, expected ${expect}`);
    return { ...response, json: body };
  };
  const get = (tag, expect, target, headers = [], options) =>
    ex(tag, expect, { method: "GET", target, headers }, options);
  const send = (tag, expect, method, target, value, headers = [JSON_TYPE], options) =>
    ex(tag, expect, { method, target, headers, body: Buffer.isBuffer(value) ? value : json(value) }, options);
  const del = (tag, expect, target) => ex(tag, expect, { method: "DELETE", target });
  const PNG_TYPE = [["Content-Type", "image/png"]];
  const JSON_TO_OCTET = [JSON_TYPE, OCTET_ACCEPT];
  const unknownId = "f".repeat(32);
  const identity = [[1, 0, 0], [0, 1, 0]];

  // --- service: health, documents, the page
  await get("", 200, "/healthz");
  await ex("head", 200, { method: "HEAD", target: "/healthz" });
  await get("", 200, "/v1/openapi.json");
  await get("", 200, "/v1/schemas/deform_request.json");
  await get("no-extension", 200, "/v1/schemas/job");
  await get("unknown", 404, "/v1/schemas/nope.json");
  await get("page", 200, "/", [], { hashText: true });
  await get("page-script", 200, "/app.js", [], { hashText: true });
  await get("missing-file", 404, "/nope.js");
  await get("unknown-path", 404, "/v1/nope");

  // --- shapes
  await get("", 200, "/v1/sample");
  const stripMesh = grid(11, 5, 1);  // 10×4 cells, 55 vertices, 80 triangles
  const strip = (await send("mesh", 201, "POST", "/v1/shapes", { name: "strip", mesh: stripMesh })).json.id;
  const squareObj = "v 0 0\nv 1 0\nv 1 1\nv 0 1\nf 1 2 3\nf 1 3 4\n";
  const square = (await send("obj", 201, "POST", "/v1/shapes", { name: "square-obj", obj: squareObj })).json.id;
  await send("off", 201, "POST", "/v1/shapes",
             { name: "triangle-off", off: "OFF\n4 2 0\n0 0 0\n2 0 0\n2 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n" });
  await send("clockwise", 201, "POST", "/v1/shapes",
             { name: "clockwise", mesh: { vertices: [[0, 0], [1, 0], [1, 1], [0, 1]], triangles: [[0, 2, 1], [0, 3, 2]] } });
  await send("bow-tie", 201, "POST", "/v1/shapes",
             { name: "bow-tie", mesh: { vertices: [[0, 0], [1, 1], [0, 2], [2, 0], [2, 2]], triangles: [[0, 1, 2], [1, 3, 4]] } });
  await get("", 200, "/v1/shapes");
  await get("", 200, `/v1/shapes/${strip}`);

  // --- pin methods on the strip
  const deform = `/v1/shapes/${strip}/deform`;
  const targets = [[0, 0], [0, 4], [10, 2], [9, 6]];
  const targetBytes = float64s(targets.flat());
  await send("before-pins", 409, "POST", deform, { method: "arap", targets });
  await send("", 200, "PUT", `/v1/shapes/${strip}/pins`,
             { pins: [{ vertex: 0 }, { vertex: 44 }, { point: [9.9, 0.1] }, { vertex: 54 }] });
  await send("arap", 200, "POST", deform, { method: "arap", targets, iterations: 20 });
  await send("arap-again", 200, "POST", deform, { method: "arap", targets, iterations: 20 });
  await send("arap-spokes-anderson", 200, "POST", deform, {
    method: "arap", targets: [[0, 0], [0, 4], [10, 3], [9, 7]], iterations: 5, tolerance: 0,
    energy_type: "spokes", acceleration: "anderson",
  });
  await send("arap-none", 200, "POST", deform,
             { method: "arap", targets: [[0, 0], [0, 4], [10, 1], [10, 5]], acceleration: "none" });
  await send("arap-binary-f64", 200, "POST", `${deform}?method=arap&iterations=10`, targetBytes, [OCTET_TYPE, OCTET_ACCEPT]);
  await send("arap-binary-f32", 200, "POST",
             `${deform}?method=arap&dtype=float32&iterations=10&energy_type=spokes&acceleration=none&tolerance=0.0001`,
             float32s([0, 0, 0, 4, 10, 2.5, 9, 6.5]), [OCTET_TYPE, OCTET_ACCEPT]);
  await send("arap-json-to-f32", 200, "POST", `${deform}?dtype=float32`, { method: "arap", targets }, JSON_TO_OCTET);
  await send("arap-binary-to-json", 200, "POST", `${deform}?method=arap`, targetBytes, [OCTET_TYPE]);
  for (const [method, extra] of [["arap-two-step", {}], ["mls-rigid", { alpha: 1 }], ["mls-similarity", { alpha: 2 }],
                                 ["mls-affine", {}], ["affine", {}], ["tps", { regularization: 0.1 }]])
    await send(method, 200, "POST", deform, { method, targets, ...extra });
  await send("mls-rigid-binary-f64", 200, "POST", deform, { method: "mls-rigid", targets, alpha: 1 }, JSON_TO_OCTET);
  await send("tps-binary-f32", 200, "POST", `${deform}?dtype=float32`,
             { method: "tps", targets: [[0, 0], [0, 4], [11, 2], [9, 6]] }, JSON_TO_OCTET);

  // --- skinning on the strip: points and a bone
  await send("lbs-before-handles", 409, "POST", deform, { method: "lbs", transforms: [] });
  await get("before-handles", 409, `/v1/shapes/${strip}/weights`);
  const handles = {
    handles: [{ type: "point", vertex: 0 }, { type: "point", point: [10, 4] }, { type: "bone", from: [3, 2], to: [7, 2] }],
  };
  await send("", 200, "PUT", `/v1/shapes/${strip}/handles`, handles);
  await send("same-again", 200, "PUT", `/v1/shapes/${strip}/handles`, handles);
  await get("json", 200, `/v1/shapes/${strip}/weights`);
  await get("binary-f64", 200, `/v1/shapes/${strip}/weights`, [OCTET_ACCEPT]);
  await get("binary-f32", 200, `/v1/shapes/${strip}/weights?dtype=float32`, [OCTET_ACCEPT]);
  await get("", 200, `/v1/shapes/${strip}/weights/0.png`);
  await get("options", 200, `/v1/shapes/${strip}/weights/2.png?width=200&wireframe=1&y_up=0`);
  await get("no-such-handle", 404, `/v1/shapes/${strip}/weights/3.png`);
  await send("lbs-matrix-target-bone", 200, "POST", deform,
             { method: "lbs", transforms: [identity, { target: [10.5, 5] }, { from: [3, 2], to: [7, 3] }] });
  await send("lbs-similarity-stretch", 200, "POST", deform, {
    method: "lbs",
    transforms: [{ rotate: 10, scale: 1.1, translate: [0.5, 0] }, { rotate: -20 }, { from: [3, 2], to: [7, 4], stretch: true }],
  });
  await send("lbs-binary-f32", 200, "POST", `${deform}?dtype=float32`,
             { method: "lbs", transforms: [identity, { target: [10, 5] }, { rotate: 15 }] }, JSON_TO_OCTET);
  await send("lbs-binary-f64", 200, "POST", deform,
             { method: "lbs", transforms: [identity, { target: [10, 4.5] }, { rotate: 5 }] }, JSON_TO_OCTET);
  await send("lbs-binary-body", 415, "POST", `${deform}?method=lbs`, float64s([0, 0]), [OCTET_TYPE]);
  await send("lbs-transform-count", 422, "POST", deform, { method: "lbs", transforms: [identity] });
  await get("with-handles", 200, `/v1/shapes/${strip}`);

  // --- a background weights job, replaced by a second one while it runs
  // (1,891 vertices × 4 handles is over the 5,000 that are answered at once)
  const big = (await send("obj-grid", 201, "POST", "/v1/shapes", { name: "grid", obj: objText(grid(61, 31, 0.1)) })).json.id;
  const point = (x, y) => ({ type: "point", point: [x, y] });
  const first = await send("job", 202, "PUT", `/v1/shapes/${big}/handles`,
                           { handles: [point(0.1, 1.5), point(2, 1.5), point(4, 1.5), point(5.9, 1.5)] });
  const second = await send("job-superseding", 202, "PUT", `/v1/shapes/${big}/handles`, {
    handles: [point(0.1, 1.5), point(3, 0.5), { type: "bone", from: [4, 1.5], to: [5.5, 1.5] }, point(3, 2.5)],
  });
  await send("lbs-weights-pending", 409, "POST", `/v1/shapes/${big}/deform`,
             { method: "lbs", transforms: [identity, {}, {}, {}] });
  await get("superseded", 200, `/v1/jobs/${first.json?.job}`, [], { pollJob: true });
  await get("done", 200, `/v1/jobs/${second.json?.job}`, [], { pollJob: true });
  await get("unknown", 404, `/v1/jobs/${unknownId}-${"0".repeat(32)}`);
  await send("lbs-grid-binary", 200, "POST", `/v1/shapes/${big}/deform`, {
    method: "lbs", transforms: [identity, { target: [3, 0.2] }, { from: [4, 1.5], to: [5.4, 2] }, { rotate: 10 }],
  }, JSON_TO_OCTET);

  // --- cut-outs from small pictures
  const rgba = blobPng(4), rgb = blobPng(3);
  const boundary = "wire-record-boundary-7f3a";
  const FORM_TYPE = [["Content-Type", `multipart/form-data; boundary=${boundary}`]];
  const imagePart = { name: "image", filename: "blob.png", type: "image/png", content: rgba };
  const blob = (await send("png", 201, "POST", "/v1/shapes?name=blob&density=fine", rgba, PNG_TYPE)).json.id;
  await send("multipart", 201, "POST", "/v1/shapes",
             multipart(boundary, [imagePart, { name: "density", content: "coarse" }, { name: "name", content: "blob-form" }]),
             FORM_TYPE);
  const cutout = {
    name: "blob-rgb", color_tolerance: 0.2, max_area: 40, min_angle: 20, expand: 1, simplify: 1, min_speck_area: 4,
  };
  await send("png-rgb-options", 201, "POST", `/v1/shapes${q(cutout)}`, rgb, PNG_TYPE);
  await send("not-a-picture", 422, "POST", "/v1/shapes?name=broken", Buffer.from("not a picture at all"), PNG_TYPE);
  await send("unknown-parameter", 400, "POST", "/v1/shapes?densty=fine", rgba, PNG_TYPE);
  await get("", 200, `/v1/shapes/${blob}/image`);
  const blobShape = await get("cutout", 200, `/v1/shapes/${blob}`);
  await get("from-mesh", 404, `/v1/shapes/${strip}/image`);

  // --- rendering
  await send("blob", 200, "PUT", `/v1/shapes/${blob}/pins`, { pins: [{ point: [12, 16] }, { point: [36, 16] }] });
  await send("blob-arap", 200, "POST", `/v1/shapes/${blob}/deform`,
             { method: "arap", targets: [[12, 16], [38, 9]], iterations: 30 });
  const renderPng = `/v1/shapes/${blob}/render.png`, render = `/v1/shapes/${blob}/render`;
  await get("default", 200, renderPng);
  await get("wireframe-pins-white", 200, `${renderPng}?width=120&wireframe=true&pins=true&background=ffffff`);
  await get("source-hash-colour", 200, `${renderPng}?viewport=source&background=%23336699`);
  await get("box-rgba", 200, `${renderPng}${q({ box: [0, 0, 48, 32], height: 64, background: [10, 20, 30, 200] })}`);
  await get("pin-depth", 200, `${renderPng}${q({ pin_depth: [1, 0], width: 96 })}`);
  await get("unknown-parameter", 400, `${renderPng}?widht=10`);
  await send("source-pin-depth", 200, "POST", render, { viewport: "source", pin_depth: [0, 1] });
  await send("box-vertices", 200, "POST", render,
             { viewport: { box: [0, 0, 24, 16] }, width: 50, vertices: blobShape.json?.mesh?.vertices ?? [] });
  await send("empty-object", 200, "POST", render, {});
  await ex("no-body", 400, { method: "POST", target: render, body: Buffer.alloc(0) });
  await send("heatmap-before-handles", 409, "POST", render, { heatmap: 0 });
  await get("handles-heatmap", 200, `/v1/shapes/${strip}/render.png?handles=true&heatmap=2&heatmap_opacity=0.5&width=200`);
  const depths = stripMesh.triangles.map((_, i) => i % 3);
  await get("triangle-depth", 200, `/v1/shapes/${strip}/render.png${q({ triangle_depth: depths, wireframe: true })}`);
  await send("source-without-picture", 422, "POST", `/v1/shapes/${strip}/render`, { viewport: "source" });

  // --- poses and interpolation on the strip
  const poses = `/v1/shapes/${strip}/poses`, interpolate = `/v1/shapes/${strip}/interpolate`;
  const sheared = stripMesh.vertices.map(([x, y]) => [x + 0.25 * y, y]);
  const toB = { from: "rest", to: { pose: "B" } };
  const PNG_ACCEPT = [JSON_TYPE, ["Accept", "image/png"]];
  await send("current", 201, "POST", poses, { name: "B" });
  await send("replaced", 200, "POST", poses, { name: "B" });
  await send("vertices", 201, "POST", poses, { name: "C", vertices: sheared });
  await send("bad-name", 400, "POST", poses, { name: "a b" });
  await get("", 200, poses);
  await get("", 200, `${poses}/B`);
  await send("arap", 200, "POST", interpolate, { ...toB, t: [0, 0.5, 1], method: "arap" });
  await send("linear", 200, "POST", interpolate, { from: { pose: "B" }, to: { pose: "C" }, t: 0.25, method: "linear" });
  await send("anchor-extrapolate", 200, "POST", interpolate, { from: "rest", to: "current", t: [-0.5, 1.5], anchor: 0 });
  await send("binary-f64", 200, "POST", interpolate, { ...toB, t: [0, 0.5, 1] }, JSON_TO_OCTET);
  await send("binary-f32", 200, "POST", `${interpolate}?dtype=float32`,
             { from: "rest", to: { pose: "C" }, t: [0.25, 0.75] }, JSON_TO_OCTET);
  await send("png-strip", 200, "POST", interpolate, { ...toB, t: [0, 0.5, 1], frame_width: 64 }, PNG_ACCEPT);
  await send("gif", 200, "POST", interpolate, { ...toB, t: [0, 0.25, 0.5, 0.75, 1], frame_width: 48, fps: 10 },
             [JSON_TYPE, ["Accept", "image/gif"]]);
  await send("textured-png-strip", 200, "POST", `/v1/shapes/${blob}/interpolate`,
             { from: "rest", to: "current", t: [0, 1], frame_width: 48 }, PNG_ACCEPT);
  await send("unknown-pose", 422, "POST", interpolate, { from: "rest", to: { pose: "Z" }, t: 1 });
  await send("t-out-of-range", 400, "POST", interpolate, { from: "rest", to: "current", t: 3 });
  await del("", 204, `${poses}/C`);
  await get("deleted", 404, `${poses}/C`);

  // --- the image warp
  const warp = (params) => `/v1/warp${q(params)}`;
  const two = { rest: [[10, 10], [38, 22]], targets: [[12, 8], [36, 24]] };
  await send("rigid", 200, "POST", warp(two), rgba, PNG_TYPE);
  await send("similarity-options", 200, "POST",
             warp({ ...two, variant: "similarity", alpha: 2, cell_size: 4, background: "ffffff" }), rgba, PNG_TYPE);
  await send("affine", 200, "POST",
             warp({ rest: [[10, 10], [38, 10], [24, 24]], targets: [[10, 12], [40, 8], [24, 26]], variant: "affine" }),
             rgb, PNG_TYPE);
  await send("multipart", 200, "POST", "/v1/warp", multipart(boundary, [
    imagePart, { name: "rest", content: "[[10,10],[38,22]]" }, { name: "targets", content: "[[14,10],[38,20]]" },
    { name: "variant", content: "rigid" },
  ]), FORM_TYPE);
  await send("json-body", 415, "POST", warp(two), { image: "none" });
  await send("missing-targets", 400, "POST", warp({ rest: two.rest }), rgba, PNG_TYPE);
  await send("affine-collinear", 422, "POST",
             warp({ rest: [[10, 10], [20, 10], [30, 10]], targets: [[10, 10], [20, 12], [30, 10]], variant: "affine" }),
             rgba, PNG_TYPE);

  // --- errors
  const pins = `/v1/shapes/${strip}/pins`;
  const raw = (text) => Buffer.from(text);
  await send("malformed-json", 400, "POST", "/v1/shapes", raw('{"name": "x", "mesh": '));
  await send("unknown-member", 400, "POST", deform, { method: "arap", target: targets });
  await send("unknown-nested-member", 400, "PUT", pins, { pins: [{ vertex: 0 }, { vertx: 4 }] });
  await send("wrong-type", 400, "POST", deform, { method: "arap", targets, iterations: "ten" });
  await send("nan-literal", 400, "POST", deform, raw('{"method": "arap", "targets": [[NaN, 0], [0, 4], [10, 2], [9, 6]]}'));
  await send("overflowing-number", 422, "POST", deform,
             raw('{"method": "arap", "targets": [[1e999, 0], [0, 4], [10, 2], [9, 6]]}'));
  await send("binary-nan", 422, "POST", `${deform}?method=arap`, float64s([NaN, 0, 0, 4, 10, 2, 9, 6]), [OCTET_TYPE]);
  await send("binary-ragged", 400, "POST", `${deform}?method=arap`, Buffer.alloc(20), [OCTET_TYPE]);
  await send("binary-unknown-parameter", 400, "POST", `${deform}?method=arap&iteration=3`, targetBytes, [OCTET_TYPE]);
  await send("vertex-out-of-range", 422, "PUT", pins, { pins: [{ vertex: 0 }, { vertex: 999 }] });
  await send("point-outside", 422, "PUT", pins, { pins: [{ point: [50, 50] }] });
  await send("target-count", 422, "POST", deform, { method: "arap", targets: [[0, 0]] });
  await send("unknown-method", 400, "POST", deform, { method: "arap2", targets });
  await send("bad-dtype", 400, "POST", `${deform}?dtype=float16`, { method: "arap", targets }, JSON_TO_OCTET);
  await send("handle-coincident", 422, "PUT", `/v1/shapes/${strip}/handles`,
             { handles: [{ type: "point", vertex: 0 }, point(0, 0)] });
  await send("degenerate-mesh", 422, "POST", "/v1/shapes",
             { name: "flat", mesh: { vertices: [[0, 0], [1, 0], [2, 0]], triangles: [[0, 1, 2]] } });
  await send("no-mesh", 400, "POST", "/v1/shapes", { name: "nothing" });
  await get("unknown-shape", 404, `/v1/shapes/${unknownId}`);
  await send("unknown-shape", 404, "POST", `/v1/shapes/${unknownId}/deform`, { method: "arap", targets });
  await del("unknown-shape", 404, `/v1/shapes/${unknownId}`);
  await send("text-plain", 415, "PUT", pins, raw('{"pins": []}'), [["Content-Type", "text/plain"]]);
  await ex("", 405, { method: "PUT", target: "/healthz", body: Buffer.alloc(0) });
  await del("", 405, "/v1/shapes");
  await send("", 405, "POST", `/v1/shapes/${strip}`, {});
  await get("bad-host", 403, "/v1/sample", [["Host", "evil.example"]]);
  await get("bad-host", 200, "/healthz", [["Host", "evil.example:8080"]]);
  const triangleObj = "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n";
  await send("cross-origin", 403, "POST", "/v1/shapes", { name: "cross", obj: triangleObj },
             [JSON_TYPE, ["Origin", "http://evil.example"]]);
  await send("same-origin", 201, "POST", "/v1/shapes", { name: "same-origin", obj: triangleObj },
             [JSON_TYPE, ["Origin", `http://127.0.0.1:${main.port}`]]);
  await ex("preflight-not-allowed", 403, {
    method: "OPTIONS", target: "/v1/shapes",
    headers: [["Origin", "http://evil.example"], ["Access-Control-Request-Method", "POST"]],
  });
  await del("", 204, `/v1/shapes/${square}`);
  await get("deleted", 404, `/v1/shapes/${square}`);

  // --- a server with a 1 MiB body limit, an API key and one CORS origin
  const key = ["Authorization", `Bearer ${API_KEY}`];
  const opts = { server: limits };
  await get("no-key", 401, "/v1/sample", [], opts);
  await get("wrong-key", 401, "/v1/sample", [["Authorization", "Bearer not-the-key-0123456789"]], opts);
  await get("key", 200, "/v1/sample", [key], opts);
  await send("body-too-large", 413, "POST", "/v1/shapes", Buffer.alloc(1200 * 1024, 0x20), [JSON_TYPE, key], opts);
  await ex("preflight-allowed", 204, {
    method: "OPTIONS", target: "/v1/shapes", headers: [["Origin", ALLOWED_ORIGIN], ["Access-Control-Request-Method", "POST"]],
  }, opts);
  await send("allowed-origin", 201, "POST", "/v1/shapes", { name: "cors", obj: triangleObj },
             [JSON_TYPE, key, ["Origin", ALLOWED_ORIGIN]], opts);
  await get("no-key", 401, "/metrics", [], opts);

  // --- last: the main server's health, and both servers' metrics
  await get("end", 200, "/healthz");
  const metrics = [];
  for (const [server, headers] of [[main, []], [limits, [key]]]) {
    const request = { method: "GET", target: "/metrics", headers };
    const response = await exchange(server.port, request);
    const samples = response.body.toString("utf8").split("\n").map((line) => {
      if (line === "" || line.startsWith("#")) return rec.norm(line);
      const match = /^([A-Za-z_:][A-Za-z0-9_:]*(?:\{.*\})?)\s+\S+(?:\s+\S+)?$/.exec(line);
      return match ? `${rec.norm(match[1])} <v>` : `UNPARSED ${rec.norm(line)}`;
    });
    const head = rec.describeResponse({ ...response, body: Buffer.alloc(0) }).slice(0, -2)
      .map((line) => (/^content-length:/i.test(line) ? "Content-Length: <n>" : line));
    metrics.push("=== request", ...rec.describeRequest(server, request, response.sentHeaders),
                 "=== response", ...head, "", ...samples);
  }
  rec.write(METRICS_FILE, metrics);
}

// ---------------------------------------------------------------- compare

/// Unified diff of two line arrays with three lines of context, or "".
function unifiedDiff(a, b, nameA, nameB) {
  let start = 0;
  while (start < a.length && start < b.length && a[start] === b[start]) ++start;
  let endA = a.length, endB = b.length;
  while (endA > start && endB > start && a[endA - 1] === b[endB - 1]) --endA, --endB;
  if (start === endA && start === endB) return "";
  // Edit script of the middle by longest common subsequence.
  const midA = a.slice(start, endA), midB = b.slice(start, endB);
  const ops = [];  // [" " | "-" | "+", line]
  if (midA.length * midB.length <= 2.5e7) {
    const n = midA.length, m = midB.length;
    const lcs = new Uint32Array((n + 1) * (m + 1));
    for (let i = n - 1; i >= 0; --i)
      for (let j = m - 1; j >= 0; --j)
        lcs[i * (m + 1) + j] = midA[i] === midB[j] ? lcs[(i + 1) * (m + 1) + j + 1] + 1
          : Math.max(lcs[(i + 1) * (m + 1) + j], lcs[i * (m + 1) + j + 1]);
    let i = 0, j = 0;
    while (i < n || j < m) {
      if (i < n && j < m && midA[i] === midB[j]) ops.push([" ", midA[i++]]), ++j;
      else if (i < n && (j === m || lcs[(i + 1) * (m + 1) + j] >= lcs[i * (m + 1) + j + 1])) ops.push(["-", midA[i++]]);
      else ops.push(["+", midB[j++]]);
    }
  } else {
    midA.forEach((line) => ops.push(["-", line]));
    midB.forEach((line) => ops.push(["+", line]));
  }
  const all = [...a.slice(0, start).map((l) => [" ", l]), ...ops, ...a.slice(endA).map((l) => [" ", l])];
  const out = [`--- ${nameA}`, `+++ ${nameB}`];
  const context = 3;
  let k = 0, lineA = 1, lineB = 1;
  while (k < all.length) {
    if (all[k][0] === " ") { ++k, ++lineA, ++lineB; continue; }
    // A hunk: from `context` lines before this change to `context` after the last change near it.
    let from = Math.max(0, k - context);
    let to = k;
    while (to < all.length) {
      if (all[to][0] !== " ") { ++to; continue; }
      let run = 0;
      while (to + run < all.length && all[to + run][0] === " ") ++run;
      if (to + run >= all.length || run > 2 * context) { to = Math.min(all.length, to + context); break; }
      to += run;
    }
    const back = k - from;
    const startA = lineA - back, startB = lineB - back;
    let countA = 0, countB = 0;
    const body = [];
    for (let i = from; i < to; ++i) {
      const [op, line] = all[i];
      body.push(op + line);
      if (op !== "+") ++countA;
      if (op !== "-") ++countB;
    }
    out.push(`@@ -${startA},${countA} +${startB},${countB} @@`, ...body);
    for (let i = k; i < to; ++i) {
      if (all[i][0] !== "+") ++lineA;
      if (all[i][0] !== "-") ++lineB;
    }
    k = to;
  }
  return out.join("\n");
}

function compare(dirA, dirB) {
  const list = (dir) => {
    if (!fs.existsSync(dir)) fail(`no folder ${dir}`);
    return fs.readdirSync(dir).filter((name) => RECORD_FILE.test(name) || name === METRICS_FILE);
  };
  const names = [...new Set([...list(dirA), ...list(dirB)])].sort();
  let differing = 0, same = 0, metricsDiffer = false;
  const report = [];
  for (const name of names) {
    const fileA = path.join(dirA, name), fileB = path.join(dirB, name);
    const informational = name === METRICS_FILE;
    const label = informational ? "informational (metrics formatting may differ)" : "DIFFERS";
    if (!fs.existsSync(fileA) || !fs.existsSync(fileB)) {
      report.push(`=== ${label}: ${name} only in ${fs.existsSync(fileA) ? dirA : dirB}`);
      if (informational) metricsDiffer = true;
      else ++differing;
      continue;
    }
    const a = fs.readFileSync(fileA, "utf8").split("\n"), b = fs.readFileSync(fileB, "utf8").split("\n");
    const diff = unifiedDiff(a, b, fileA, fileB);
    if (!diff) {
      ++same;
      continue;
    }
    report.push(`=== ${label}: ${name}`, diff);
    if (informational) metricsDiffer = true;
    else ++differing;
  }
  if (report.length) process.stdout.write(report.join("\n") + "\n");
  process.stdout.write(`wire-record: ${names.length} files, ${same} identical, ${differing} differing` +
                       `${metricsDiffer ? ` (and ${METRICS_FILE}, informational)` : ""}\n`);
  process.exit(differing ? 1 : 0);
}

// ---------------------------------------------------------------- main

const args = process.argv.slice(2);
const usage = "usage: wire-record.mjs --server PATH --out DIR | --compare DIR_A DIR_B";
if (args[0] === "--compare") {
  if (args.length !== 3) fail(usage);
  compare(args[1], args[2]);
} else {
  const option = (name) => {
    const at = args.indexOf(name);
    return at >= 0 ? args[at + 1] : undefined;
  };
  const binary = option("--server"), out = option("--out");
  if (!binary || !out || args.length !== 4) fail(usage);
  if (!fs.existsSync(binary)) fail(`no server binary at ${binary}`);
  record(path.resolve(binary), path.resolve(out)).catch((error) => fail(error.stack ?? String(error)));
}
