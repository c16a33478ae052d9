// A zip archive of files stored as they are (method 0, no compression),
// made in the browser: PNG frames are compressed already, so deflating them
// again would gain next to nothing. The layout is PKWARE's APPNOTE 6.3:
// a local header and the data for each file, then the central directory
// and its end record; no zip64, so at most 65,535 files and 4 GiB in all.
// Names are UTF-8 (flag bit 11). No DOM.

/// The CRC-32 table of the reflected IEEE polynomial 0xEDB88320 (zip, PNG, gzip).
const CRC_TABLE = (() => {
  const table = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    table[n] = c >>> 0;
  }
  return table;
})();

/// The CRC-32 of `bytes` (a Uint8Array), as an unsigned 32-bit number; pass
/// the CRC of what came before as `crc` to go on over several pieces. O(n).
export function crc32(bytes, crc = 0) {
  let c = ~crc >>> 0;
  for (let i = 0; i < bytes.length; i++) c = CRC_TABLE[(c ^ bytes[i]) & 0xff] ^ (c >>> 8);
  return ~c >>> 0;
}

/// MS-DOS time and date words of a Date (local time, two-second steps;
/// years before 1980 are taken as 1980).
export function dosDateTime(date) {
  const year = Math.max(1980, date.getFullYear());
  return {
    time: (date.getHours() << 11) | (date.getMinutes() << 5) | (date.getSeconds() >> 1),
    date: ((year - 1980) << 9) | ((date.getMonth() + 1) << 5) | date.getDate(),
  };
}

const LOCAL_HEADER = 30;   // bytes before a local entry's name
const CENTRAL_HEADER = 46; // bytes before a central entry's name
const END_RECORD = 22;     // the end of central directory record, without a comment
const UTF8_NAMES = 1 << 11;
const MAX_FILES = 0xffff;
const MAX_BYTES = 0xffffffff;

/// A zip archive holding `files`, [{name: string, data: Uint8Array}] in
/// that order, each stored uncompressed and dated `date`. Returns a
/// Uint8Array. Throws a RangeError past the limits of a zip without zip64
/// (65,535 files, 4 GiB). O(total size).
export function zipStore(files, date = new Date()) {
  if (files.length > MAX_FILES) throw new RangeError(`a zip holds at most ${MAX_FILES} files`);
  const encoder = new TextEncoder();
  const when = dosDateTime(date);
  const entries = files.map(({ name, data }) => ({ name: encoder.encode(name), data, crc: crc32(data) }));
  const localSize = entries.reduce((s, e) => s + LOCAL_HEADER + e.name.length + e.data.length, 0);
  const centralSize = entries.reduce((s, e) => s + CENTRAL_HEADER + e.name.length, 0);
  if (localSize + centralSize + END_RECORD > MAX_BYTES) throw new RangeError('a zip without zip64 holds at most 4 GiB');

  const out = new Uint8Array(localSize + centralSize + END_RECORD);
  const view = new DataView(out.buffer);
  let at = 0;
  const u16 = (v) => { view.setUint16(at, v, true); at += 2; };
  const u32 = (v) => { view.setUint32(at, v, true); at += 4; };
  const bytes = (b) => { out.set(b, at); at += b.length; };
  // The fields a local header and a central entry share, from "version needed" to the name's length.
  const common = (e) => {
    u16(20); u16(UTF8_NAMES); u16(0); // version needed 2.0, flags, method: stored
    u16(when.time); u16(when.date);
    u32(e.crc); u32(e.data.length); u32(e.data.length); // CRC, compressed and uncompressed sizes
    u16(e.name.length);
  };

  const offsets = [];
  for (const e of entries) {
    offsets.push(at);
    u32(0x04034b50);
    common(e);
    u16(0); // extra field length
    bytes(e.name);
    bytes(e.data);
  }
  const centralStart = at;
  entries.forEach((e, i) => {
    u32(0x02014b50);
    u16(20); // version made by: 2.0, MS-DOS attributes
    common(e);
    u16(0); u16(0); u16(0); u16(0); // extra, comment, disk number, internal attributes
    u32(0);                          // external attributes
    u32(offsets[i]);
    bytes(e.name);
  });
  u32(0x06054b50);
  u16(0); u16(0); // this disk, the disk where the directory starts
  u16(entries.length); u16(entries.length);
  u32(centralSize);
  u32(centralStart);
  u16(0); // comment length
  return out;
}
