// Reads a zip archive back, for the tests of web/zip.js and of the page's
// animation download: walks the end record, the central directory and each
// local header, checks that they agree, and returns the files. Written from
// APPNOTE 6.3 apart from the writer, with its own (bitwise) CRC-32, so that
// the two do not share a mistake. Handles stored (method 0) files only.

/// CRC-32 of bytes, one bit at a time (the reflected polynomial 0xEDB88320).
export function slowCrc32(bytes) {
  let c = 0xffffffff;
  for (const b of bytes) {
    c ^= b;
    for (let k = 0; k < 8; k++) c = (c >>> 1) ^ (0xedb88320 & -(c & 1));
  }
  return (c ^ 0xffffffff) >>> 0;
}

/// The files of a zip (a Uint8Array or Buffer): [{name, data, crc, time, date, flags}].
/// Throws an Error naming the first thing that is wrong.
export function readZip(zip) {
  const bytes = zip instanceof Uint8Array ? zip : new Uint8Array(zip);
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const need = (ok, what) => { if (!ok) throw new Error(`not a valid zip: ${what}`); };
  const end = bytes.length - 22;
  need(end >= 0 && view.getUint32(end, true) === 0x06054b50, 'no end record (without a comment) at the end');
  const count = view.getUint16(end + 10, true);
  need(view.getUint16(end + 8, true) === count, 'the counts of entries disagree');
  const dirSize = view.getUint32(end + 12, true);
  const dirStart = view.getUint32(end + 16, true);
  need(dirStart + dirSize === end, 'the central directory does not end where the end record starts');
  const decoder = new TextDecoder('utf-8', { fatal: true });
  const files = [];
  let at = dirStart;
  for (let i = 0; i < count; i++) {
    need(view.getUint32(at, true) === 0x02014b50, `central entry ${i} has no signature`);
    const flags = view.getUint16(at + 8, true);
    const method = view.getUint16(at + 10, true);
    const time = view.getUint16(at + 12, true);
    const date = view.getUint16(at + 14, true);
    const crc = view.getUint32(at + 16, true);
    const size = view.getUint32(at + 20, true);
    need(method === 0 && view.getUint32(at + 24, true) === size, `entry ${i} is not stored`);
    const nameLength = view.getUint16(at + 28, true);
    const skip = view.getUint16(at + 30, true) + view.getUint16(at + 32, true);
    const offset = view.getUint32(at + 42, true);
    const name = decoder.decode(bytes.subarray(at + 46, at + 46 + nameLength));
    at += 46 + nameLength + skip;

    need(view.getUint32(offset, true) === 0x04034b50, `the local header of ${name} has no signature`);
    need(view.getUint32(offset + 14, true) === crc && view.getUint32(offset + 18, true) === size,
         `the local header of ${name} disagrees with its central entry`);
    const localName = view.getUint16(offset + 26, true);
    const start = offset + 30 + localName + view.getUint16(offset + 28, true);
    need(decoder.decode(bytes.subarray(offset + 30, offset + 30 + localName)) === name, `the names of ${name} differ`);
    const data = bytes.subarray(start, start + size);
    need(start + size <= dirStart, `${name} runs into the central directory`);
    need(slowCrc32(data) === crc, `the CRC of ${name} is wrong`);
    files.push({ name, data, crc, time, date, flags });
  }
  need(at === end, 'the central directory has bytes after its entries');
  return files;
}
