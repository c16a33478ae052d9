// The store-only zip writer (web/zip.js), read back by tests/web/zip-read.mjs.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { crc32, dosDateTime, zipStore } from '../../../web/zip.js';
import { readZip, slowCrc32 } from '../zip-read.mjs';

const ascii = (s) => new TextEncoder().encode(s);

test('crc32 gives the check value of the standard and goes on over pieces', () => {
  assert.equal(crc32(ascii('123456789')), 0xcbf43926, 'the CRC-32/ISO-HDLC check value');
  assert.equal(crc32(new Uint8Array(0)), 0);
  assert.equal(crc32(ascii('The quick brown fox jumps over the lazy dog')), 0x414fa339);
  const bytes = Uint8Array.from({ length: 1000 }, (_, i) => (i * 7919) & 0xff);
  assert.equal(crc32(bytes.subarray(400), crc32(bytes.subarray(0, 400))), crc32(bytes), 'in two pieces');
  assert.equal(crc32(bytes), slowCrc32(bytes), 'as the bitwise definition');
});

test('dates are MS-DOS words, in two-second steps, from 1980', () => {
  assert.deepEqual(dosDateTime(new Date(2026, 11, 24, 13, 45, 31)),
                   { time: (13 << 11) | (45 << 5) | 15, date: (46 << 9) | (12 << 5) | 24 });
  assert.equal(dosDateTime(new Date(1970, 0, 1)).date >> 9, 0, 'before 1980: 1980');
});

test('a stored zip holds each file as it is, in order, with its name and CRC', () => {
  const files = [
    { name: 'frame-000.png', data: Uint8Array.from([0x89, 0x50, 0x4e, 0x47, 1, 2, 3]) },
    { name: 'empty.txt', data: new Uint8Array(0) },
    { name: 'dir/ünïcode.txt', data: ascii('hello\n') },
  ];
  const zip = zipStore(files, new Date(2026, 0, 2, 3, 4, 6));
  assert.deepEqual([...zip.subarray(0, 4)], [0x50, 0x4b, 0x03, 0x04], 'a local header first');
  const read = readZip(zip);
  assert.deepEqual(read.map((f) => f.name), files.map((f) => f.name));
  read.forEach((f, i) => {
    assert.deepEqual([...f.data], [...files[i].data], `${f.name}: the same bytes`);
    assert.equal(f.flags & (1 << 11), 1 << 11, `${f.name}: a UTF-8 name`);
    assert.deepEqual({ time: f.time, date: f.date }, dosDateTime(new Date(2026, 0, 2, 3, 4, 6)));
  });
  const expected = files.reduce((s, f) => s + 30 + 46 + 2 * ascii(f.name).length + f.data.length, 22);
  assert.equal(zip.length, expected, 'headers, names and data, nothing more');
  assert.equal(readZip(zipStore([])).length, 0, 'an empty archive is valid too');
});

test('unzip, where it is installed, tests the archive as sound', (t) => {
  let hasUnzip = true;
  try {
    execFileSync('unzip', ['-v'], { stdio: 'ignore' });
  } catch {
    hasUnzip = false;
  }
  if (!hasUnzip) {
    t.skip('unzip is not installed');
    return;
  }
  const dir = mkdtempSync(path.join(tmpdir(), 'zip-test-'));
  try {
    const file = path.join(dir, 'frames.zip');
    const big = Uint8Array.from({ length: 70000 }, (_, i) => (i * 31) & 0xff);
    writeFileSync(file, zipStore([{ name: 'a.bin', data: big }, { name: 'b.txt', data: ascii('b') }]));
    const out = execFileSync('unzip', ['-t', file], { encoding: 'utf8' });
    assert.match(out, /No errors detected/);
  } finally {
    rmSync(dir, { recursive: true, force: true });
  }
});
