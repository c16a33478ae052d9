// Three deform-server replicas sharing one store behind Debian's nginx,
// configured by deploy/nginx.conf (its upstream, listen, user, pid, log and
// temp-path lines replaced by this test's). The store is one data directory,
// or with DEFORM_REPLICA_STORE=postgresql a fresh PostgreSQL database made
// for the run (CREATE DATABASE through the maintenance URL in
// DEFORM_TEST_POSTGRES) and passed as --store. Sessions are created and used
// through nginx; one replica is killed with SIGKILL in the middle of a load
// of concurrent drags, and no client may see a failed request. Afterwards
// every session still has its pins, handles, weights and stored pose and
// deforms; the killed replica is started again, takes its sessions back and
// serves them as the others left them, and every replica sees later changes
// made by another. Polls of background jobs reach the replica running them
// (their ids carry their shape's id; nginx passes a 404 on after the ring
// changed). A replica holding an older copy of a session does not write it
// over the newer one that the session's own replica stored, and the listing
// pages through every stored session whichever replica answers.
//
// On PostgreSQL, also: two replicas addressed directly write one session at
// once (each change answered 2xx is kept, each answered 409 "superseded" is
// not made), and PostgreSQL is stopped and started again under load
// (DEFORM_TEST_POSTGRES_CTL pause / resume): meanwhile requests that need it
// are answered 503 storage_unavailable at once, then the service recovers
// by itself and nothing answered 2xx before is lost.
//
// Which replica served a request is read from nginx's access log (its
// "upstream=" field lists every replica tried) and checked against the
// replicas' own request logs.
//
// Environment: DEFORM_SERVER (the deform-server binary), NGINX (default
// /usr/sbin/nginx), DEFORM_NGINX_CONF (default deploy/nginx.conf),
// DEFORM_REPLICA_STORE (directory, the default, or postgresql), and for
// PostgreSQL DEFORM_TEST_POSTGRES, DEFORM_TEST_POSTGRES_CTL and PSQL
// (default psql). On a failure the temporary folder with every log (and the
// database) is kept and its path printed.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, writeFileSync, rmSync, existsSync, createWriteStream } from 'node:fs';
import { tmpdir } from 'node:os';
import net from 'node:net';
import path from 'node:path';
import readline from 'node:readline';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const serverBinary = process.env.DEFORM_SERVER || path.resolve(here, '../../build/server/deform-server');
const nginxBinary = process.env.NGINX || '/usr/sbin/nginx';
const nginxConf = process.env.DEFORM_NGINX_CONF || path.resolve(here, '../../deploy/nginx.conf');
const storeKind = process.env.DEFORM_REPLICA_STORE || 'directory';
const pg = storeKind === 'postgresql';
const psqlBinary = process.env.PSQL || 'psql';

const REPLICAS = 3;
const SESSIONS = 30;
const BAR_COLUMNS = 40;      // vertices per row of each session's 2-row bar
const JOB_SESSIONS = 3;      // shapes whose weights are computed by a background job
const JOB_COLUMNS = 1300;    // 2 × 1300 vertices × 2 handles: past the 5,000 of a background job
const CLIENTS = 6;           // concurrent dragging clients
const LOAD_MS = 10_000;      // length of the drag load
const KILL_AT_MS = 3_000;    // when, into the load, a replica is killed
const SAME = 1e-9;           // mesh units within which two stored poses count as equal
const HANDLE_EVERY = 3;      // every third session also has skinning handles and weights
const RACE_POSES = 24;       // stored poses each of two racing replicas adds to one session
const RACE_PINS = 30;        // pin sets each of them sets
const OUTAGE_MS = 3_000;     // how long PostgreSQL is down
const RECOVER_MS = 15_000;   // by when, after PostgreSQL is back, every session takes changes again
const HANG_MS = 6_000;       // the longest any request may take while PostgreSQL is down
const LOAD_PACE_MS = 20;     // pause between two requests of one client in the outage load
const LOAD_POSES = 30;       // most poses the outage load stores on one session
const PAGE = 7;              // shapes per page of the listing

const tmp = mkdtempSync(path.join(tmpdir(), 'deform-deploy-'));
const dataDir = path.join(tmp, 'data');
const nginxDir = path.join(tmp, 'nginx');
const accessLog = path.join(nginxDir, 'access.log');
const errorLog = path.join(nginxDir, 'error.log');
let nginx;
let baseUrl;
const replicas = [];
const sessions = [];          // { id, pins, held, owner }
let victim;                   // the replica killed during the load
let failed = false;
let race;                     // the session two replicas write at once
const database = pg ? `deform_replicas_${process.pid}_${Date.now().toString(36)}` : undefined;
let storeUrl;                 // --store of every replica

// ------------------------------------------------------------ processes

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

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/// Runs a program to its end (without blocking the event loop, so that the
/// load goes on meanwhile): { code, stdout, stderr }.
function run(file, args) {
  return new Promise((resolve) => {
    const child = spawn(file, args, { stdio: ['ignore', 'pipe', 'pipe'] });
    let stdout = '', stderr = '';
    child.stdout.on('data', (d) => { stdout += d; });
    child.stderr.on('data', (d) => { stderr += d; });
    child.once('error', (e) => resolve({ code: -1, stdout, stderr: stderr + e.message }));
    child.once('close', (code) => resolve({ code, stdout, stderr }));
  });
}

/// Runs one SQL statement on the database of `url`.
async function psql(url, sql) {
  const r = await run(psqlBinary, [url, '-X', '-q', '-v', 'ON_ERROR_STOP=1', '-c', sql]);
  assert.equal(r.code, 0, `${psqlBinary} ${sql}: ${r.stderr}`);
}

/// The URL of `database` on the server of the maintenance URL `maintenance`.
function databaseUrl(maintenance, name) {
  const url = new URL(maintenance);
  url.pathname = `/${name}`;
  return url.toString();
}

/// An error that ends waitFor at once.
function fatal(message) {
  return Object.assign(new Error(message), { fatal: true });
}

async function waitFor(what, ms, check) {
  const deadline = Date.now() + ms;
  for (;;) {
    try {
      if (await check()) return;
    } catch (e) {
      if (e.fatal) throw e;
      // not there yet
    }
    if (Date.now() > deadline) throw new Error(`${what} within ${ms} ms`);
    await sleep(50);
  }
}

/// Starts replica `index` on its port and waits for its /healthz. Its stdout
/// and stderr lines are kept in `replica.lines` and in replica-<index>.log.
async function startReplica(replica) {
  const child = spawn(serverBinary, [
    '--host', '127.0.0.1', '--port', String(replica.port),
    ...(pg ? ['--store', storeUrl] : ['--data-dir', dataDir]),
    '--threads', '4', '--log-format', 'json', '--list-shapes', 'on',
  ], { stdio: ['ignore', 'pipe', 'pipe'] });
  replica.child = child;
  replica.exited = new Promise((resolve) => {
    child.once('exit', resolve);
    child.once('error', (e) => { replica.error = e; resolve(); });
  });
  const log = createWriteStream(path.join(tmp, `replica-${replica.index}.log`), { flags: 'a' });
  for (const stream of [child.stdout, child.stderr]) {
    readline.createInterface({ input: stream }).on('line', (line) => {
      replica.lines.push(line);
      log.write(line + '\n');
    });
  }
  await waitFor(`replica ${replica.index} did not answer on port ${replica.port}`, 20_000, async () => {
    if (replica.error || child.exitCode !== null)
      throw fatal(`replica ${replica.index} (${serverBinary}) exited: ${replica.error?.message ?? child.exitCode}`);
    return (await fetch(`http://${replica.address}/healthz`)).ok;
  });
}

/// The paths of the requests a replica logged as served with `status`.
function servedPaths(replica, method, status) {
  const paths = [];
  for (const line of replica.lines) {
    let message;
    try {
      message = JSON.parse(line).message;
    } catch {
      continue;
    }
    const m = /^(\S+) (\S+) (\d+) [\d.]+ ms$/.exec(message ?? '');
    if (m && m[1] === method && Number(m[3]) === status) paths.push(m[2]);
  }
  return paths;
}

/// deploy/nginx.conf with this test's replicas, port and paths. Every line it
/// replaces must be there exactly once, so the test runs the real file or fails.
function nginxConfig(text, port) {
  const replace = (pattern, replacement, what) => {
    const count = (text.match(new RegExp(pattern.source, 'gm')) || []).length;
    assert.equal(count, 1, `deploy/nginx.conf has exactly one ${what}`);
    text = text.replace(pattern, replacement);
  };
  const root = typeof process.getuid === 'function' && process.getuid() === 0;
  // As root the workers would run as www-data, which cannot enter this
  // test's private temporary folder; otherwise "user" only draws a warning.
  replace(/^user\s+[^;]+;$/m, root ? 'user root;' : '', '"user" line');
  replace(/^pid\s+[^;]+;$/m, `pid ${nginxDir}/nginx.pid;`, '"pid" line');
  replace(/^error_log\s+[^;]+;$/m, `error_log ${errorLog} info;`, '"error_log" line');
  replace(/^(\s*)access_log\s+\S+\s+deform;$/m, `$1access_log ${accessLog} deform;`, '"access_log" line');
  for (const kind of ['client_body', 'proxy', 'fastcgi', 'uwsgi', 'scgi'])
    replace(new RegExp(`^(\\s*)${kind}_temp_path\\s+[^;]+;$`, 'm'), `$1${kind}_temp_path ${nginxDir}/${kind};`,
            `"${kind}_temp_path" line`);
  replace(/^(\s*)listen\s+[^;]+;\s*# listen:client$/m, `$1listen 127.0.0.1:${port};`, 'client "listen" line');
  const block = /(# replicas:begin\n)([\s\S]*?)(\n\s*# replicas:end)/;
  const m = block.exec(text);
  assert.ok(m, 'deploy/nginx.conf marks its upstream servers with "replicas:begin" and "replicas:end"');
  const servers = m[2].split('\n');
  assert.equal(servers.length, REPLICAS, `deploy/nginx.conf lists ${REPLICAS} replicas`);
  const ours = servers.map((line, i) => {
    assert.match(line, /^\s*server\s+\S+/, `"${line}" is a server line`);
    return line.replace(/^(\s*server\s+)\S+/, `$1${replicas[i].address}`);
  });
  return text.replace(block, `$1${ours.join('\n')}$3`);
}

function killAll() {
  for (const r of replicas) if (r.child && r.child.exitCode === null && r.child.signalCode === null) r.child.kill('SIGKILL');
  // nginx's master stops its workers on SIGTERM; a SIGKILL would leave them running.
  if (nginx && nginx.exitCode === null && nginx.signalCode === null) nginx.kill('SIGTERM');
}
process.on('exit', killAll);

// ---------------------------------------------------------------- HTTP

/// A request to nginx; callAt sends it to one replica (its address) instead.
function call(method, url, body, options) {
  return request(baseUrl, method, url, body, options);
}

function callAt(address, method, url, body) {
  return request(`http://${address}`, method, url, body);
}

async function request(base, method, url, body, { timeout = 60_000 } = {}) {
  const response = await fetch(base + url, {
    method,
    headers: body === undefined ? {} : { 'Content-Type': 'application/json' },
    body: body === undefined ? undefined : JSON.stringify(body),
    signal: AbortSignal.timeout(timeout),
  });
  const text = await response.text();
  let json;
  try {
    json = JSON.parse(text);
  } catch {
    json = undefined;
  }
  return { status: response.status, json, text };
}

async function expect(status, method, url, body) {
  const reply = await call(method, url, body);
  assert.equal(reply.status, status, `${method} ${url}: ${reply.text.slice(0, 300)}`);
  return reply.json;
}

/// A bar of 2 rows × `columns` vertices, one unit apart; vertex i + j·columns is (i, j).
function bar(columns, name) {
  const vertices = [];
  for (let j = 0; j < 2; j++) for (let i = 0; i < columns; i++) vertices.push([i, j]);
  const triangles = [];
  for (let i = 0; i + 1 < columns; i++)
    triangles.push([i, i + 1, columns + i + 1], [i, columns + i + 1, columns + i]);
  return { name, mesh: { vertices, triangles } };
}

/// Targets for `pins` of a bar: the bar bent by `angle` radians about (0, ½),
/// each pin turned by the share of the angle its column has.
function targets(pins, angle) {
  return pins.map((v) => {
    const x = v % BAR_COLUMNS, y = Math.floor(v / BAR_COLUMNS);
    const a = (angle * x) / (BAR_COLUMNS - 1);
    const [dx, dy] = [x, y - 0.5];
    return [dx * Math.cos(a) - dy * Math.sin(a), 0.5 + dx * Math.sin(a) + dy * Math.cos(a)];
  });
}

/// Each line of nginx's access log (log_format deform) as
/// { method, path, status, key, upstreams: [address...], upstreamStatus: [...] },
/// once the lines of the requests answered so far are written (nginx writes
/// a request's line just after its answer).
async function accessLines() {
  await sleep(150);
  if (!existsSync(accessLog)) return [];
  const lines = [];
  for (const line of readFileSync(accessLog, 'utf8').split('\n')) {
    const m = /"(\S+) (\S+) HTTP\/[\d.]+" (\d+) .* key=(\S+) upstream=(.*?) upstream_status=(.*?) upstream_rt=/.exec(line);
    if (!m) continue;
    lines.push({
      method: m[1], path: m[2], status: Number(m[3]), key: m[4],
      upstreams: m[5].split(/[,:] (?=\d)/).map((s) => s.trim()).filter((s) => s !== '-'),
      upstreamStatus: m[6].split(/[,:] /).map((s) => s.trim()),
    });
  }
  return lines;
}

const sessionOf = (p) => /^\/v1\/shapes\/([0-9a-f]{32})(?:\/|$|\?)/.exec(p)?.[1];
const last = (list) => list[list.length - 1];
const replicaAt = (address) => replicas.find((r) => r.address === address);

function maxDistance(a, b) {
  assert.equal(a.length, b.length);
  return a.reduce((m, p, i) => Math.max(m, Math.hypot(p[0] - b[i][0], p[1] - b[i][1])), 0);
}

function maxDifference(a, b) {
  assert.equal(a.length, b.length);
  return a.reduce((m, row, i) => row.reduce((n, x, j) => Math.max(n, Math.abs(x - b[i][j])), m), 0);
}

/// Checks that session `s` answers through nginx with its pins, handles,
/// weights and stored pose and deforms, and returns the pose of that deform.
async function checkSession(s, angle) {
  const shape = await expect(200, 'GET', `/v1/shapes/${s.id}`);
  assert.deepEqual(shape.pins.map((p) => p.vertex), s.pins, `session ${s.id} keeps its pins`);
  if (s.handles) {
    assert.deepEqual(shape.handles, s.handles, `session ${s.id} keeps its handles`);
    // The report as it was made: the stored weights were read, not computed again.
    assert.deepEqual(shape.weights, s.weightsReport, `session ${s.id} keeps the report of its weights`);
    const { weights } = await expect(200, 'GET', `/v1/shapes/${s.id}/weights`);
    assert.ok(maxDifference(weights, s.weights) < 1e-12, `session ${s.id} keeps its weights`);
  }
  const held = await expect(200, 'GET', `/v1/shapes/${s.id}/poses/held`);
  assert.ok(maxDistance(held.vertices, s.held) < SAME, `session ${s.id} keeps its stored pose`);
  const deformed = await expect(200, 'POST', `/v1/shapes/${s.id}/deform`,
                                { method: 'arap', targets: targets(s.pins, angle) });
  assert.equal(deformed.vertices.length, 2 * BAR_COLUMNS);
  return deformed.vertices;
}

// ---------------------------------------------------------------- setup

before(async () => {
  try {
    await setUp();
  } catch (e) {
    failed = true;
    throw e;
  }
});

async function setUp() {
  if (pg) {
    const maintenance = process.env.DEFORM_TEST_POSTGRES;
    assert.ok(maintenance, 'DEFORM_TEST_POSTGRES names a PostgreSQL database where CREATE DATABASE may be run');
    await psql(maintenance, `CREATE DATABASE ${database}`);
    storeUrl = databaseUrl(maintenance, database);
    console.log(`store: ${storeUrl}`);
  }
  mkdirSync(dataDir, { recursive: true });
  mkdirSync(nginxDir, { recursive: true });
  const ports = new Set();
  while (ports.size < REPLICAS + 1) ports.add(await freePort());
  const [clientPort, ...replicaPorts] = [...ports];
  for (let i = 0; i < REPLICAS; i++)
    replicas.push({ index: i, port: replicaPorts[i], address: `127.0.0.1:${replicaPorts[i]}`, lines: [] });
  // One after the other, each once the previous one answers, so that the
  // first makes the sample shape and the others find it.
  for (const r of replicas) await startReplica(r);

  const conf = path.join(nginxDir, 'nginx.conf');
  writeFileSync(conf, nginxConfig(readFileSync(nginxConf, 'utf8'), clientPort));
  nginx = spawn(nginxBinary, ['-p', nginxDir, '-c', conf, '-g', 'daemon off;'],
                { stdio: ['ignore', 'inherit', 'inherit'] });
  nginx.exited = new Promise((resolve) => {
    nginx.once('exit', resolve);
    nginx.once('error', (e) => { nginx.error = e; resolve(); });
  });
  baseUrl = `http://127.0.0.1:${clientPort}`;
  await waitFor(`nginx did not answer on port ${clientPort} (see ${errorLog})`, 10_000, async () => {
    if (nginx.error || nginx.exitCode !== null)
      throw fatal(`nginx (${nginxBinary}) exited: ${nginx.error?.message ?? nginx.exitCode} (see ${errorLog})`);
    return (await fetch(baseUrl + '/healthz')).ok;
  });
}

after(async () => {
  killAll();
  await Promise.all([nginx?.exited, ...replicas.map((r) => r.exited)]);
  if (failed) {
    console.log(`kept for inspection: ${tmp}${storeUrl ? ` and ${storeUrl}` : ''}`);
    if (existsSync(errorLog)) console.log(readFileSync(errorLog, 'utf8').split('\n').slice(-30).join('\n'));
  } else {
    rmSync(tmp, { recursive: true, force: true });
    if (storeUrl) await psql(process.env.DEFORM_TEST_POSTGRES, `DROP DATABASE IF EXISTS ${database} WITH (FORCE)`);
  }
});

/// test() that remembers a failure, so that the logs are kept.
function step(name, options, fn) {
  if (typeof options === 'function') [options, fn] = [{}, options];
  test(name, options, async (t) => {
    try {
      await fn(t);
    } catch (e) {
      if (!options.todo) failed = true;
      throw e;
    }
  });
}

// ---------------------------------------------------------------- tests

step('sessions created through nginx are served by any replica, each by one', async () => {
  for (let s = 0; s < SESSIONS; s++) {
    const { id } = await expect(201, 'POST', '/v1/shapes', bar(BAR_COLUMNS, `bar-${s}`));
    // Both ends held, and one vertex along the bottom that differs by session.
    const pins = [0, BAR_COLUMNS, BAR_COLUMNS - 1, 2 * BAR_COLUMNS - 1, 5 + (s % 30)];
    const set = await expect(200, 'PUT', `/v1/shapes/${id}/pins`, { pins: pins.map((vertex) => ({ vertex })) });
    assert.deepEqual(set.pins.map((p) => p.vertex), pins);
    await expect(200, 'POST', `/v1/shapes/${id}/deform`, { method: 'arap', targets: targets(pins, 0.8) });
    const held = await expect(201, 'POST', `/v1/shapes/${id}/poses`, { name: 'held' });
    sessions.push({ id, pins, held: held.vertices });
  }

  // nginx: every request that names a session went to one replica, the
  // first one tried (nothing failed), and the sessions are spread over all.
  const lines = await accessLines();
  const created = lines.filter((l) => l.method === 'POST' && l.path === '/v1/shapes');
  assert.equal(created.length, SESSIONS);
  for (const s of sessions) {
    const mine = lines.filter((l) => sessionOf(l.path) === s.id);
    assert.equal(mine.length, 3, `3 requests of session ${s.id} in the access log`);
    for (const l of mine) assert.equal(l.upstreams.length, 1, `${l.method} ${l.path} went to one replica`);
    const owners = new Set(mine.map((l) => l.upstreams[0]));
    assert.equal(owners.size, 1, `session ${s.id} went to one replica, not ${[...owners]}`);
    s.owner = replicaAt([...owners][0]);
    assert.ok(s.owner, `session ${s.id} went to a known replica`);
  }
  const owned = replicas.map((r) => sessions.filter((s) => s.owner === r).length);
  const createdOn = replicas.map((r) => created.filter((l) => l.upstreams[0] === r.address).length);
  console.log(`sessions owned per replica: ${owned.join(', ')}; created per replica: ${createdOn.join(', ')}`);
  for (const [i, n] of owned.entries()) assert.ok(n > 0, `replica ${i} owns sessions (${owned})`);

  // The replicas' own logs agree: each session's pins were set on its owner only.
  for (const s of sessions)
    for (const r of replicas)
      assert.equal(servedPaths(r, 'PUT', 200).includes(`/v1/shapes/${s.id}/pins`), r === s.owner,
                   `replica ${r.index} ${r === s.owner ? 'set' : 'did not set'} the pins of ${s.id}`);
  // Creating a shape lands on any replica; one created on another replica
  // than its owner was read from the shared data directory by the owner.
  const elsewhere = sessions.filter((s, k) => created[k].upstreams[0] !== s.owner.address).length;
  console.log(`sessions created on another replica than their owner: ${elsewhere} of ${SESSIONS}`);
});

step('handles set on some sessions are stored with their weights', async () => {
  for (const [k, s] of sessions.entries()) {
    if (k % HANDLE_EVERY !== 0) continue;
    // 2 × 40 vertices × 2 handles: computed while the request waits.
    const set = await expect(200, 'PUT', `/v1/shapes/${s.id}/handles`, {
      handles: [{ type: 'point', vertex: 0 }, { type: 'point', vertex: BAR_COLUMNS - 1 }],
    });
    assert.ok(set.weights, `the weights of ${s.id} are ready`);
    s.handles = set.handles;
    s.weightsReport = set.weights;
    s.weights = (await expect(200, 'GET', `/v1/shapes/${s.id}/weights`)).weights;
    assert.equal(s.weights.length, 2 * BAR_COLUMNS);
  }
  for (const s of sessions) if (s.handles) await checkSession(s, 0.8);
});

step('background jobs are found through nginx, routed by the shape id they carry', async () => {
  const jobs = [];
  for (let k = 0; k < JOB_SESSIONS; k++) {
    const { id } = await expect(201, 'POST', '/v1/shapes', bar(JOB_COLUMNS, `long-bar-${k}`));
    const accepted = await expect(202, 'PUT', `/v1/shapes/${id}/handles`, {
      handles: [{ type: 'point', vertex: 0 }, { type: 'point', vertex: JOB_COLUMNS - 1 }],
    });
    assert.equal(accepted.job.slice(0, 33), `${id}-`);
    assert.match(accepted.job, /^[0-9a-f]{32}-[0-9a-f]{32}$/);
    jobs.push({ shape: id, job: accepted.job });
  }
  for (const j of jobs) {
    await waitFor(`job ${j.job} did not finish`, 30_000, async () => {
      const poll = await call('GET', `/v1/jobs/${j.job}`);
      if (poll.status !== 200) throw fatal(`GET /v1/jobs/${j.job}: ${poll.status} ${poll.text.slice(0, 300)}`);
      if (poll.json.status === 'failed') throw fatal(`job ${j.job} failed: ${JSON.stringify(poll.json.error)}`);
      return poll.json.status === 'done';
    });
    const shape = await expect(200, 'GET', `/v1/shapes/${j.shape}`);
    assert.ok(shape.weights, `shape ${j.shape} has its weights`);
  }
  const lines = await accessLines();
  let retried = 0;
  for (const j of jobs) {
    const owner = lines.find((l) => l.method === 'PUT' && l.path === `/v1/shapes/${j.shape}/handles`).upstreams[0];
    for (const l of lines.filter((x) => x.path === `/v1/jobs/${j.job}`)) {
      assert.equal(last(l.upstreams), owner, `the poll of job ${j.job} was answered by the replica running it`);
      assert.deepEqual(l.upstreamStatus.slice(0, -1).filter((s) => s !== '404'), [],
                       'only 404 answers were passed on to the next replica');
      if (l.upstreams.length > 1) retried++;
    }
  }
  console.log(`job polls passed on after a 404: ${retried}`);
});

step('a replica killed with SIGKILL during concurrent drags fails no request', async () => {
  // The replica holding the most sessions.
  victim = replicas.reduce((a, b) =>
    (sessions.filter((s) => s.owner === b).length > sessions.filter((s) => s.owner === a).length ? b : a));
  const before = (await accessLines()).length;
  const start = Date.now();
  const failures = [];
  let requests = 0;
  let killedAt;
  const killer = (async () => {
    await sleep(KILL_AT_MS);
    killedAt = Date.now() - start;
    victim.child.kill('SIGKILL');
    await victim.exited;
  })();
  const client = async (c) => {
    const mine = sessions.filter((_, i) => i % CLIENTS === c);
    for (let k = 0; Date.now() - start < LOAD_MS; k++) {
      const s = mine[k % mine.length];
      const t = (Date.now() - start) / 1000;
      const read = k % 5 === 4;
      try {
        const reply = read
          ? await call('GET', `/v1/shapes/${s.id}`)
          : await call('POST', `/v1/shapes/${s.id}/deform`,
                       { method: 'arap', targets: targets(s.pins, 0.8 * Math.sin(2 * Math.PI * t + c)) });
        requests++;
        if (reply.status !== 200 || (!read && reply.json?.vertices?.length !== 2 * BAR_COLUMNS))
          failures.push(`${t.toFixed(3)} s ${read ? 'GET' : 'deform'} ${s.id}: ${reply.status} ${reply.text.slice(0, 200)}`);
      } catch (e) {
        requests++;
        failures.push(`${t.toFixed(3)} s ${read ? 'GET' : 'deform'} ${s.id}: ${e.cause?.message ?? e.message}`);
      }
    }
  };
  await Promise.all([killer, ...Array.from({ length: CLIENTS }, (_, c) => client(c))]);
  const seconds = (Date.now() - start) / 1000;

  const lines = (await accessLines()).slice(before);
  const retried = lines.filter((l) => l.upstreams.length > 1);
  const errors = existsSync(errorLog) ? readFileSync(errorLog, 'utf8') : '';
  const refused = (errors.match(/Connection refused\) while connecting to upstream/g) || []).length;
  const cut = (errors.match(/upstream prematurely closed connection|Connection reset by peer\) while reading/g) || []).length;
  console.log(`load: ${requests} requests in ${seconds.toFixed(1)} s from ${CLIENTS} clients, ` +
              `replica ${victim.index} (${sessions.filter((s) => s.owner === victim).length} sessions) ` +
              `killed at ${(killedAt / 1000).toFixed(1)} s; ${failures.length} failed; ` +
              `${retried.length} passed on to another replica (${refused} refused connections, ` +
              `${cut} answers cut off by the kill)`);
  assert.deepEqual(failures.slice(0, 20), [], `${failures.length} of ${requests} requests failed`);
  assert.equal(lines.length, requests, 'nginx logged every request');
  assert.ok(retried.length > 0, 'some requests met the killed replica and were passed on');
  for (const l of retried) assert.equal(l.upstreams[0], victim.address, `only requests to the killed replica were retried (${l.upstreams})`);

  // After the kill each of the victim's sessions moved to one other replica;
  // the other sessions stayed where they were.
  for (const s of sessions) {
    const served = new Set(lines.filter((l) => sessionOf(l.path) === s.id).map((l) => last(l.upstreams)));
    if (s.owner === victim) {
      served.delete(victim.address);
      assert.equal(served.size, 1, `session ${s.id} of the killed replica moved to one replica, not ${[...served]}`);
    } else {
      assert.deepEqual([...served], [s.owner.address], `session ${s.id} stayed on its replica`);
    }
  }
});

step('after the kill every session keeps its pins and stored pose and deforms', async () => {
  for (const s of sessions) await checkSession(s, 0.5);
});

step('the restarted replica takes its sessions back as the others left them', async () => {
  await startReplica(victim);
  const mine = sessions.filter((s) => s.owner === victim);
  // nginx tries it again once fail_timeout has passed since its last failure.
  await waitFor('nginx did not send the sessions back to the restarted replica', 15_000, async () => {
    await expect(200, 'GET', `/v1/shapes/${mine[0].id}`);
    return last(await accessLines()).upstreams.at(-1) === victim.address;
  });
  // The replicas that stood in for it may still write the drags of their
  // last second (the flush interval) over the files: see the last test.
  await sleep(1500);
  const before = (await accessLines()).length;
  for (const s of sessions) s.pose = await checkSession(s, -0.4);
  for (const l of (await accessLines()).slice(before)) {
    const s = sessions.find((x) => x.id === sessionOf(l.path));
    assert.deepEqual(l.upstreams, [s.owner.address], `${l.method} ${l.path} went to the session's own replica`);
  }
});

step('a change made on one replica is seen by every replica', async () => {
  // New pins and a new stored pose for every session, through nginx (so on
  // their owners); then each replica, asked directly, must answer with them,
  // also those holding an older copy in memory (the stand-ins of the killed
  // replica's sessions).
  for (const s of sessions) {
    s.pins = [0, BAR_COLUMNS, 2 * BAR_COLUMNS - 1];
    await expect(200, 'PUT', `/v1/shapes/${s.id}/pins`, { pins: s.pins.map((vertex) => ({ vertex })) });
    await expect(200, 'POST', `/v1/shapes/${s.id}/deform`, { method: 'arap', targets: targets(s.pins, 0.3) });
    s.held = (await expect(200, 'POST', `/v1/shapes/${s.id}/poses`, { name: 'held' })).vertices;
  }
  for (const r of replicas) {
    for (const s of sessions) {
      const shape = await (await fetch(`http://${r.address}/v1/shapes/${s.id}`)).json();
      assert.deepEqual(shape.pins?.map((p) => p.vertex), s.pins, `replica ${r.index} sees the new pins of ${s.id}`);
      const held = await (await fetch(`http://${r.address}/v1/shapes/${s.id}/poses/held`)).json();
      assert.ok(maxDistance(held.vertices, s.held) < SAME, `replica ${r.index} sees the new stored pose of ${s.id}`);
    }
  }
});

// A replica that held a session before the ring moved it (a replica that
// came back, or a replica that one nginx took for dead while another did
// not) still has that session in memory, with the drags of its last second
// not yet written. Its flusher must not write that older copy over the file
// the session's new replica has written since: that would undo pins and
// stored poses that were answered as stored.
step('a replica holding an older copy does not write it over a newer change', async () => {
  const s = sessions[0];
  const other = replicas.find((r) => r !== s.owner);
  // The other replica reads the session and drags it (its pose changes in
  // memory only; its flusher writes it within a second) ...
  const drag = await fetch(`http://${other.address}/v1/shapes/${s.id}/deform`, {
    method: 'POST', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ method: 'arap', targets: targets(s.pins, 0.9) }),
  });
  assert.equal(drag.status, 200);
  // ... while the session's own replica sets new pins and stores a pose.
  s.pins = [0, BAR_COLUMNS, BAR_COLUMNS - 1, 2 * BAR_COLUMNS - 1];
  await expect(200, 'PUT', `/v1/shapes/${s.id}/pins`, { pins: s.pins.map((vertex) => ({ vertex })) });
  await expect(201, 'POST', `/v1/shapes/${s.id}/poses`, { name: 'after' });
  await sleep(2500);
  const shape = await expect(200, 'GET', `/v1/shapes/${s.id}`);
  assert.deepEqual(shape.pins.map((p) => p.vertex), s.pins, 'the pins set on the owner are kept');
  await expect(200, 'GET', `/v1/shapes/${s.id}/poses/after`);
});

// ------------------------------------------------------------ PostgreSQL

const pinsOf = (reply) => reply.json?.pins?.map((p) => p.vertex);
const superseded = (reply) => reply.status === 409 && reply.json?.error?.code === 'superseded';
const stored = (reply) => reply.status === 200 || reply.status === 201;
const samePins = (a, b) => JSON.stringify(a) === JSON.stringify(b);

/// Two replicas, each sent to directly (past nginx's hash), write one session
/// in a tight loop each. Every write is answered 2xx, or 409 "superseded"
/// when the replica's copy was older than the stored one (the change is then
/// not made, and the replica reads the session again).
if (pg) step('two replicas writing one session at once lose no change they answered 2xx', async () => {
  const { id } = await expect(201, 'POST', '/v1/shapes', bar(BAR_COLUMNS, 'race'));
  race = { id };
  await expect(200, 'PUT', `/v1/shapes/${id}/pins`, { pins: [0, BAR_COLUMNS].map((vertex) => ({ vertex })) });
  const writers = [replicas[0], replicas[1]];
  for (const r of writers) assert.equal((await callAt(r.address, 'GET', `/v1/shapes/${id}`)).status, 200);
  const rest = bar(BAR_COLUMNS).mesh.vertices;
  const unexpected = (r, what, reply) => `replica ${r.index}, ${what}: ${reply.status} ${reply.text.slice(0, 200)}`;

  // Stored poses, every name once: each one answered 2xx is there at the
  // end with its vertices, each one answered 409 is not.
  const poseAnswers = await Promise.all(writers.map(async (r, w) => {
    const answers = [];
    for (let k = 0; k < RACE_POSES; k++) {
      const name = `race-${w}-${k}`;
      const vertices = rest.map(([x, y]) => [x + w, y + (k + 1) / 16]);
      const reply = await callAt(r.address, 'POST', `/v1/shapes/${id}/poses`, { name, vertices });
      assert.ok(stored(reply) || superseded(reply), unexpected(r, `pose ${name}`, reply));
      answers.push({ name, vertices, ok: stored(reply) });
    }
    return answers;
  }));
  // Pin sets, each different: the final set is the last one a writer had
  // answered 2xx, and the later of the two writers' last ones when one was
  // answered before the other was sent.
  const pinAnswers = await Promise.all(writers.map(async (r, w) => {
    const answers = [];
    for (let k = 0; k < RACE_PINS; k++) {
      const pins = [0, BAR_COLUMNS, 2 * BAR_COLUMNS - 1, w === 0 ? 1 + k : BAR_COLUMNS + 1 + k];
      const sent = performance.now();
      const reply = await callAt(r.address, 'PUT', `/v1/shapes/${id}/pins`, { pins: pins.map((vertex) => ({ vertex })) });
      const answered = performance.now();
      assert.ok(stored(reply) || superseded(reply), unexpected(r, `pins ${pins}`, reply));
      if (stored(reply)) assert.deepEqual(pinsOf(reply), pins, `replica ${r.index} answered with the pins it was sent`);
      answers.push({ pins, ok: stored(reply), sent, answered });
    }
    return answers;
  }));
  const counts = (answers) => answers.map((a) => `${a.filter((x) => x.ok).length}/${a.length}`).join(' and ');
  console.log(`race: stored poses answered 2xx ${counts(poseAnswers)}, pin sets ${counts(pinAnswers)} (the rest 409 superseded)`);
  for (const [w, r] of writers.entries()) {
    assert.ok(poseAnswers[w].some((a) => a.ok), `replica ${r.index} stored some of its poses`);
    assert.ok(pinAnswers[w].some((a) => a.ok), `replica ${r.index} set some of its pins`);
  }

  const lastPins = pinAnswers.map((answers) => answers.filter((a) => a.ok).at(-1));
  let allowed = lastPins;
  if (lastPins[0].answered < lastPins[1].sent) allowed = [lastPins[1]];
  if (lastPins[1].answered < lastPins[0].sent) allowed = [lastPins[0]];
  const names = poseAnswers.flat();
  // Through nginx and from every replica directly, once they have caught up.
  for (const [where, ask] of [['nginx', (m, u) => call(m, u)],
                              ...replicas.map((r) => [`replica ${r.index}`, (m, u) => callAt(r.address, m, u)])]) {
    let shown;
    try {
      await waitFor('the final pins', 5_000, async () => {
        shown = pinsOf(await ask('GET', `/v1/shapes/${id}`));
        return allowed.some((a) => samePins(a.pins, shown));
      });
    } catch {
      assert.fail(`${where}: the final pins [${shown}] are not the last answered ([${allowed.map((a) => a.pins).join('] or [')}])`);
    }
    const list = (await ask('GET', `/v1/shapes/${id}/poses`)).json.poses.map((p) => p.name);
    for (const a of names)
      assert.equal(list.includes(a.name), a.ok, `${where}: pose ${a.name}, answered ${a.ok ? '2xx' : '409'}, is ${a.ok ? '' : 'not '}there`);
  }
  for (const a of names.filter((x) => x.ok)) {
    const { vertices } = await expect(200, 'GET', `/v1/shapes/${id}/poses/${a.name}`);
    assert.ok(maxDistance(vertices, a.vertices) < SAME, `pose ${a.name} has the vertices it was stored with`);
  }
});

/// Pauses or resumes the fixture's PostgreSQL: DEFORM_TEST_POSTGRES_CTL is
/// "tests/postgres/pg-server.sh DIR", which takes `pg-server.sh pause DIR`
/// (stop the server, keeping its data) and `pg-server.sh resume DIR`.
async function postgresCtl(command) {
  const ctl = process.env.DEFORM_TEST_POSTGRES_CTL;
  assert.ok(ctl, 'DEFORM_TEST_POSTGRES_CTL names the script that pauses and resumes PostgreSQL, and its folder');
  const [script, ...folder] = ctl.trim().split(/\s+/);
  const r = await run(script, [command, ...folder]);
  assert.equal(r.code, 0, `${script} ${command} ${folder.join(' ')}: ${r.stderr}`);
}

if (pg) step('PostgreSQL stopped under load: 503 storage_unavailable meanwhile, then recovery by itself', async () => {
  // Four pins on every session, so that a change of pins of uncertain
  // outcome (answered 503) never changes how many targets a drag has.
  for (const s of sessions) {
    s.pins = [0, BAR_COLUMNS, 2 * BAR_COLUMNS - 1, 7];
    await expect(200, 'PUT', `/v1/shapes/${s.id}/pins`, { pins: s.pins.map((vertex) => ({ vertex })) });
    s.poses = new Map();      // stored by this load and answered 2xx: name → vertices
  }
  const before = (await accessLines()).length;
  const start = performance.now();
  const marks = {};
  const records = [];
  let loading = true;
  const kinds = ['deform', 'get', 'pins', 'deform', 'pose'];
  const client = async (c) => {
    const mine = sessions.filter((_, i) => i % CLIENTS === c);
    for (let k = 0; loading; k++) {
      const s = mine[k % mine.length];
      let kind = kinds[Math.floor(k / mine.length) % kinds.length];
      if (kind === 'pose' && s.poses.size >= LOAD_POSES) kind = 'pins';
      const rec = { s, kind, sent: performance.now() - start };
      try {
        let reply;
        if (kind === 'deform') {
          const t = rec.sent / 1000;
          reply = await call('POST', `/v1/shapes/${s.id}/deform`,
                             { method: 'arap', targets: targets(s.pins, 0.8 * Math.sin(2 * Math.PI * t + c)) }, { timeout: 30_000 });
        } else if (kind === 'get') {
          reply = await call('GET', `/v1/shapes/${s.id}`, undefined, { timeout: 30_000 });
        } else if (kind === 'pins') {
          rec.pins = [0, BAR_COLUMNS, 2 * BAR_COLUMNS - 1, 5 + (k % 30)];
          reply = await call('PUT', `/v1/shapes/${s.id}/pins`, { pins: rec.pins.map((vertex) => ({ vertex })) }, { timeout: 30_000 });
        } else {
          rec.name = `load-${c}-${k}`;
          reply = await call('POST', `/v1/shapes/${s.id}/poses`, { name: rec.name }, { timeout: 30_000 });
          if (stored(reply)) s.poses.set(rec.name, reply.json.vertices);
        }
        Object.assign(rec, { status: reply.status, error: reply.json?.error, text: reply.text.slice(0, 200) });
      } catch (e) {
        rec.failure = e.cause?.message ?? e.message;
      }
      rec.answered = performance.now() - start;
      records.push(rec);
      await sleep(LOAD_PACE_MS);
    }
  };
  const changes = () => records.filter((r) => r.kind === 'pins' || r.kind === 'pose');
  const control = (async () => {
    try {
      await sleep(1_500);
      marks.stopping = performance.now() - start;
      await postgresCtl('pause');
      marks.down = performance.now() - start;
      await sleep(OUTAGE_MS);
      marks.starting = performance.now() - start;
      await postgresCtl('resume');
      marks.up = performance.now() - start;
      // The load goes on until every session took a change sent after
      // PostgreSQL was back, or for RECOVER_MS.
      const recovered = () => sessions.every((s) => changes().some((r) => r.s === s && r.sent >= marks.up && stored(r)));
      while (!recovered() && performance.now() - start < marks.up + RECOVER_MS) await sleep(100);
      await sleep(500);
    } finally {
      loading = false;
    }
  })();
  await Promise.all([control, ...Array.from({ length: CLIENTS }, (_, c) => client(c))]);

  const t = (ms) => `${(ms / 1000).toFixed(2)} s`;
  const show = (r) => `${t(r.sent)} ${r.kind} ${r.s.id}: ${r.failure ?? `${r.status} ${r.text}`}`;
  const refused = records.filter((r) => r.status === 503);
  const downChanges = changes().filter((r) => r.sent >= marks.down && r.answered <= marks.starting);
  const firstAfter = sessions.map((s) => changes().find((r) => r.s === s && r.sent >= marks.up && stored(r)));
  const slowest = records.reduce((m, r) => Math.max(m, r.answered - r.sent), 0);
  console.log(`outage: ${records.length} requests; PostgreSQL stopped ${t(marks.stopping)}–${t(marks.down)}, ` +
              `started ${t(marks.starting)}–${t(marks.up)}; ${refused.length} answered 503 ` +
              `(${t(Math.min(...refused.map((r) => r.sent)))} to ${t(Math.max(...refused.map((r) => r.answered)))}; ` +
              `${kinds.filter((k, i) => kinds.indexOf(k) === i).map((k) => `${k} ${refused.filter((r) => r.kind === k).length}`).join(', ')}), ` +
              `${downChanges.length} changes sent while it was down; slowest answer ${t(slowest)}; every session ` +
              `took a change again ${firstAfter.every(Boolean) ? t(Math.max(...firstAfter.map((r) => r.answered)) - marks.up) : 'never'} after the start`);

  for (const r of replicas)
    assert.ok(r.child.exitCode === null && r.child.signalCode === null, `replica ${r.index} is still running`);
  const wrong = records.filter((r) => r.failure || ![200, 201, 503].includes(r.status));
  assert.deepEqual(wrong.slice(0, 10).map(show), [], `${wrong.length} requests failed otherwise than with a 503`);
  for (const r of refused) {
    assert.equal(r.error?.code, 'storage_unavailable', show(r));
    assert.match(r.error?.message ?? '', /stor|database|postgres/i, `the message names the storage: ${show(r)}`);
  }
  assert.ok(slowest <= HANG_MS, `every request was answered within ${HANG_MS} ms (the slowest took ${slowest.toFixed(0)} ms)`);
  assert.ok(downChanges.length > 0, 'changes were sent while PostgreSQL was down');
  assert.deepEqual(downChanges.filter(stored).map(show), [], 'no change was answered as stored while PostgreSQL was down');
  const late = sessions.filter((s, i) => !firstAfter[i] || firstAfter[i].answered > marks.up + RECOVER_MS);
  assert.deepEqual(late.map((s) => s.id), [], `every session took changes again within ${RECOVER_MS} ms of the start`);
  // nginx passed nothing on: no replica stopped answering.
  const lines = (await accessLines()).slice(before);
  assert.equal(lines.length, records.length, 'nginx logged every request');
  assert.deepEqual(lines.filter((l) => l.upstreams.length > 1).map((l) => `${l.method} ${l.path} ${l.upstreams}`), [],
                   'no request was passed on to another replica');

  // Nothing answered as stored is lost: the pins are the last set answered
  // 2xx, or one sent after it whose answer was a 503 (its outcome unknown to
  // the client); every pose answered 2xx is there as it was answered.
  await sleep(1_500);
  for (const s of sessions) {
    const mine = records.filter((r) => r.s === s && r.kind === 'pins');
    const lastOk = mine.map(stored).lastIndexOf(true);
    const allowed = [lastOk < 0 ? s.pins : mine[lastOk].pins, ...mine.slice(lastOk + 1).map((r) => r.pins)];
    const shape = await expect(200, 'GET', `/v1/shapes/${s.id}`);
    const pins = shape.pins.map((p) => p.vertex);
    assert.ok(allowed.some((a) => samePins(a, pins)), `session ${s.id} has the pins last answered as set (${pins} is not ${allowed.join(' or ')})`);
    s.pins = pins;
    const names = (await expect(200, 'GET', `/v1/shapes/${s.id}/poses`)).poses.map((p) => p.name);
    for (const [name, vertices] of s.poses) {
      assert.ok(names.includes(name), `session ${s.id} has its pose ${name}`);
      const pose = await expect(200, 'GET', `/v1/shapes/${s.id}/poses/${name}`);
      assert.ok(maxDistance(pose.vertices, vertices) < SAME, `session ${s.id} has its pose ${name} as it was stored`);
    }
    await checkSession(s, 0.2);
  }

  // And the replicas hear of each other's changes again.
  for (const s of sessions) {
    s.pins = [0, BAR_COLUMNS, 2 * BAR_COLUMNS - 1, 3];
    await expect(200, 'PUT', `/v1/shapes/${s.id}/pins`, { pins: s.pins.map((vertex) => ({ vertex })) });
  }
  for (const r of replicas)
    for (const s of sessions)
      await waitFor(`replica ${r.index} did not see the new pins of ${s.id}`, 5_000, async () =>
        samePins(pinsOf(await callAt(r.address, 'GET', `/v1/shapes/${s.id}`)), s.pins));
});

step('the listing pages through every stored session, whichever replica answers', async () => {
  const ids = [...sessions.map((s) => s.id), ...(race ? [race.id] : [])];
  const pages = async (ask) => {
    const listed = [];
    let after = '';
    for (let n = 0; n < 100; n++) {
      const reply = await ask(`/v1/shapes?limit=${PAGE}${after ? `&after=${after}` : ''}`);
      assert.equal(reply.status, 200, reply.text.slice(0, 300));
      const { shapes, next } = reply.json;
      assert.ok(shapes.length <= PAGE, `a page has at most ${PAGE} shapes`);
      listed.push(...shapes.map((x) => x.id));
      if (next === undefined) return listed;
      assert.equal(next, shapes.at(-1).id, 'next is the last id of the page');
      after = next;
    }
    assert.fail('the listing ended within 100 pages');
  };
  const before = (await accessLines()).length;
  const listed = await pages((u) => call('GET', u));
  const answered = new Set((await accessLines()).slice(before).map((l) => last(l.upstreams)));
  console.log(`listing: ${listed.length} shapes in ${Math.ceil(listed.length / PAGE)} pages, answered by ${answered.size} replicas`);
  assert.deepEqual(listed, [...listed].sort(), 'in id order');
  assert.equal(new Set(listed).size, listed.length, 'each shape once');
  for (const id of ids) assert.ok(listed.includes(id), `shape ${id} is listed`);
  for (const r of replicas)
    assert.deepEqual(await pages((u) => callAt(r.address, 'GET', u)), listed, `replica ${r.index} lists the same shapes`);
});
