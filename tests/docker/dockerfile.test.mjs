// The Dockerfile's conventions, checked in a second without building it (the
// real build and run is scripts/container-test.sh): npm's dockerfilelint finds
// no issue, the image is built by the same scripts/deform.sh steps the README
// and CI use, the run stage holds the server and its libraries but no build
// tools, and it runs as an unprivileged user with a volume, a port, a health
// check and a clean stop.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { readFileSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.resolve(here, '../..');
const dockerfile = path.join(root, 'Dockerfile');
const text = readFileSync(dockerfile, 'utf8');
// Instructions with their continuation lines joined.
const instructions = text.replace(/\\\n/g, ' ').split('\n').map((l) => l.trim())
  .filter((l) => l && !l.startsWith('#'));
const stages = [];
for (const line of instructions) {
  if (/^FROM\s/i.test(line)) stages.push([]);
  stages[stages.length - 1].push(line);
}

test('dockerfilelint finds no issue', () => {
  const bin = path.join(here, 'node_modules', '.bin', 'dockerfilelint');
  const out = execFileSync(bin, ['-o', 'json', dockerfile], { encoding: 'utf8' });
  const report = JSON.parse(out);
  const issues = report.files.flatMap((f) => f.issues);
  assert.deepEqual(issues, [], JSON.stringify(issues, null, 1));
});

test('both stages are Debian 12 slim, the build stage uses the README\'s install and build script', () => {
  assert.equal(stages.length, 2, 'a build stage and a run stage');
  for (const stage of stages) assert.match(stage[0], /^FROM debian:bookworm-slim\b/);
  assert.match(stages[0][0], /\sAS build$/i);
  const build = stages[0].join('\n');
  assert.match(build, /scripts\/deform\.sh install\b/);
  assert.match(build, /scripts\/deform\.sh build deform-server\b/);
  // Only the server is compiled: no test or benchmark programs.
  assert.match(build, /-DDEFORM_BUILD_TESTS=OFF/);
  assert.match(build, /-DDEFORM_BUILD_BENCH=OFF/);
  // The README's test command is the one CI runs.
  const ci = readFileSync(path.join(root, '.ci', 'run'), 'utf8');
  assert.match(ci, /scripts\/deform\.sh test\b/);
  assert.match(readFileSync(path.join(root, 'README.md'), 'utf8'), /scripts\/deform\.sh test/);
});

test('the packages are installed before the sources are copied, so a source edit keeps that layer', () => {
  const build = stages[0];
  const install = build.findIndex((l) => /^RUN\s.*scripts\/deform\.sh install\b/.test(l));
  const copyAll = build.findIndex((l) => /^COPY\s+\.\s+\.$/.test(l));
  assert.ok(install > 0 && copyAll > 0, 'an install step and a COPY . .');
  assert.ok(install < copyAll, 'scripts/deform.sh install runs before COPY . .');
  const copies = build.slice(0, install).filter((l) => /^COPY\s/.test(l));
  assert.deepEqual(copies, ['COPY scripts/deform.sh scripts/deform.sh'], 'only the install script before it');
  // The compile goes through ccache (scripts/deform.sh build makes it the
  // compiler launcher and installs it), whose directory is by default a
  // build cache mount (kept between builds, never part of a layer); a build
  // may name another, as scripts/container-test.sh does with the host's.
  const compile = build.find((l) => /scripts\/deform\.sh build deform-server\b/.test(l));
  const mount = compile.match(/--mount=type=cache,(?:[^\s]*,)?target=(\S+?)(?:,|\s)/);
  assert.ok(mount, 'a cache mount on the compile step');
  const script = readFileSync(path.join(root, 'scripts', 'deform.sh'), 'utf8');
  assert.match(script, /-DCMAKE_CXX_COMPILER_LAUNCHER=ccache/);
  assert.match(script, /^PACKAGES=\([^)]*\bccache\b/m, 'the install step installs ccache');
  const arg = build.join('\n').match(/^ARG CCACHE_DIR=(\S+)$/m);
  assert.ok(arg && arg[1] === mount[1], 'CCACHE_DIR is by default the mounted directory');
  assert.match(build.join('\n'), /^ENV CCACHE_DIR=\$CCACHE_DIR\s/m);
});

test('the run stage holds the server and the shared objects it loads, no packages or build tools', () => {
  const run = stages[1];
  const joined = run.join('\n');
  assert.doesNotMatch(joined, /apt-get|\bapt\s+install|dpkg\s+-i/, 'the run stage installs no packages');
  assert.ok(run.some((l) => /^COPY\s+--from=build\s/.test(l)), 'files come from the build stage');
  assert.match(joined, /\bldconfig\b/, 'the copied libraries are made known to the loader');
  assert.match(joined, /ldd .*deform-server.*not found/, 'the build fails if a library is missing');
  // The build stage gathers the ldd closure of the server and of curl (the
  // health check's client), and the copyright files of their packages.
  const build = stages[0].join('\n');
  assert.match(build, /ldd build\/server\/deform-server \/usr\/bin\/curl/);
  assert.match(build, /\/usr\/share\/doc\/\$pkg\/copyright/);
  assert.match(text, /install -m 755 (-s )?build\/server\/deform-server/);
});

test('the image runs unprivileged, with its data volume, port, health check and stop signal', () => {
  const run = stages[1];
  const user = run.filter((l) => /^USER\s/i.test(l)).pop();
  assert.ok(user, 'a USER instruction');
  assert.doesNotMatch(user, /^USER\s+(root|0)\b/i);
  assert.match(run.join('\n'), /useradd .*--uid 10001\b/);
  assert.ok(run.some((l) => /^VOLUME\s+\/data\b/.test(l)), 'VOLUME /data');
  assert.ok(run.some((l) => /^EXPOSE\s+8080\b/.test(l)), 'EXPOSE 8080');
  const health = run.find((l) => /^HEALTHCHECK\s/.test(l));
  assert.ok(health, 'a HEALTHCHECK');
  assert.match(health, /curl -fsS "http:\/\/127\.0\.0\.1:\$\{DEFORM_PORT\}\/healthz"/,
    'the health check asks /healthz on the port the server was given');
  assert.ok(run.some((l) => /^STOPSIGNAL\s+SIGTERM\b/.test(l)), 'STOPSIGNAL SIGTERM');
  const env = run.filter((l) => /^ENV\s/.test(l)).join(' ');
  for (const setting of ['DEFORM_HOST=0.0.0.0', 'DEFORM_PORT=8080', 'DEFORM_DATA_DIR=/data',
    'DEFORM_WEB_DIR=/usr/share/deform/web', 'OMP_WAIT_POLICY=PASSIVE', 'MALLOC_ARENA_MAX=2',
    'GLIBC_TUNABLES=glibc.malloc.hugetlb=1'])
    assert.ok(env.split(/\s+/).includes(setting), `ENV ${setting}`);
  assert.ok(run.some((l) => /^ENTRYPOINT\s+\["deform-server"\]/.test(l)), 'the server is the entry point');
});

test('the build context leaves out build trees, node_modules and .git', () => {
  const ignored = readFileSync(path.join(root, '.dockerignore'), 'utf8').split('\n').map((l) => l.trim());
  for (const entry of ['build*/', '**/node_modules/', '.git/']) assert.ok(ignored.includes(entry), entry);
});
