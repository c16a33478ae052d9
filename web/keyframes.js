// The keys of an animation and its frames, as plain data. A key is a pose
// stored on the server under a name `key-<n>` ({name, vertices: #V×2});
// the animation goes through the keys in order, each segment between two
// neighbours interpolated rigid-as-possibly by the server at
// `framesPerSegment` frames, so that key i is frame i × framesPerSegment.
// No DOM.

export const KEY_PREFIX = 'key-';
const KEY_NAME = /^key-(\d+)$/;

/// Whether a stored pose's name is a key's.
export const isKeyName = (name) => KEY_NAME.test(name);

/// The keys' names among the stored poses' `names`, in key order (by number).
export const keyNames = (names) =>
  names.filter(isKeyName).sort((a, b) => Number(KEY_NAME.exec(a)[1]) - Number(KEY_NAME.exec(b)[1]));

/// A name for a new key, after every key name in `names`: key-1, key-2, ...
export function nextKeyName(names) {
  const numbers = names.filter(isKeyName).map((n) => Number(KEY_NAME.exec(n)[1]));
  return `${KEY_PREFIX}${Math.max(0, ...numbers) + 1}`;
}

/// The interpolation parameters of one segment's frames: 0, 1/n, …,
/// (n − 1)/n; the last segment also ends on its second key (t = 1).
export function segmentTimes(framesPerSegment, last) {
  const n = Math.max(1, Math.floor(framesPerSegment));
  const times = Array.from({ length: n }, (_, k) => k / n);
  if (last) times.push(1);
  return times;
}

/// The segments between consecutive keys, [{from, to, times}] with key
/// names, in order; none for fewer than two keys.
export function segments(keys, framesPerSegment) {
  const out = [];
  for (let i = 0; i + 1 < keys.length; i++) {
    out.push({ from: keys[i].name, to: keys[i + 1].name, times: segmentTimes(framesPerSegment, i + 2 === keys.length) });
  }
  return out;
}

/// How many frames the animation of `keyCount` keys has: (keys − 1) × n + 1,
/// or the lone key itself.
export const frameCount = (keyCount, framesPerSegment) =>
  (keyCount < 2 ? keyCount : (keyCount - 1) * Math.max(1, Math.floor(framesPerSegment)) + 1);

/// The file names of `count` frames, numbered from 0 with as many digits
/// as the last needs (at least three), so that they sort in order.
export function frameNames(count, base = 'frame') {
  const digits = Math.max(3, String(Math.max(0, count - 1)).length);
  return Array.from({ length: count }, (_, i) => `${base}-${String(i).padStart(digits, '0')}.png`);
}

/// What names the animation of `keys` at `framesPerSegment`, so that frames
/// made for it are not used for another.
export const animationKey = (keys, framesPerSegment) => `${keys.map((k) => k.name).join(',')}@${framesPerSegment}`;
