// What the page tells the user to do next, in its own words, from the
// state of the editor. No DOM.

/// The hint for the editor's state:
///   hasShape     whether a shape is open
///   method       the method's {short, bones, turnsPins}
///   pins, bones  how many of each there are (bones count under LBS only)
///   parts        how many parts (components) the shape has
///   unheld       how many of them no handle holds (components.js)
///   offView      'partly' | 'outside' when the pose is not wholly on the canvas
export function hintFor({ hasShape, method, pins, bones = 0, parts = 1, unheld = 0, offView = 'inside' }) {
  if (!hasShape) return 'No shapes yet: drop a PNG cut-out or an OBJ / OFF mesh on the page.';
  const handles = pins + (method.bones ? bones : 0);
  if (offView === 'outside') return 'The shape is out of view: press F (or Fit) to bring it back.';
  if (handles === 0) {
    return method.bones ? 'Click the shape to pin it, or Shift+drag on it to draw a bone.'
                        : 'Click the shape to pin it.';
  }
  if (unheld > 0) {
    return unheld === 1 ? 'One part of the shape has no pin and stays behind: click it to pin it too.'
                        : `${unheld} parts of the shape have no pin and stay behind: click them to pin them too.`;
  }
  if (offView === 'partly') return 'Part of the shape is off the view: F fits it again.';
  const turn = method.turnsPins ? ' Turn the selected pin by its ring or Alt+wheel.' : '';
  if (parts > 1) return `Every part has a pin: drag one to move its part; more pins in a part turn and bend it.${turn}`;
  if (handles === 1) return `Drag the pin to move the shape; add a second pin.${turn}`;
  if (handles === 2 && pins === 2) return `Two pins turn the shape; add a third to bend it.${turn}`;
  return `Drag a pin to bend the shape; right-click a pin to remove it; ? lists the keys.${turn}`;
}

/// The message for a click that hit no part of the shape.
export const OUTSIDE_SHAPE = "That's outside the shape: click on it.";

/// The message while a handle set's weights are computed; `fraction` in
/// [0, 1], or 0 before the first figure.
export const computingWeights = (fraction) =>
  (fraction > 0 ? `Computing weights… ${Math.round(fraction * 100)} %` : 'Computing weights…');

const count = (n, one, many = `${one}s`) => `${n.toLocaleString('en')} ${n === 1 ? one : many}`;

/// What a cut-out meshed again says: its new and old vertex counts, how
/// many pins it kept, and how many it dropped and why (`outside`: their
/// points are outside the new outline; `shared`: a kept pin holds their
/// vertex already); with `bones` {kept, dropped}, the same of the bones.
export function remeshMessage({ vertices, before, kept, outside = 0, shared = 0, bones = null }) {
  const head = `Meshed again: ${count(vertices, 'vertex', 'vertices')} (was ${before.toLocaleString('en')}); ` +
    `${count(kept, 'pin')} kept, at rest`;
  return pinsPart(head, outside, shared) + bonesPart(bones);
}

/// What re-meshing did to the bones {kept, dropped}: nothing for none.
function bonesPart(bones) {
  if (!bones || bones.kept + bones.dropped === 0) return '';
  const kept = ` ${count(bones.kept, 'bone')} kept, at rest`;
  if (!bones.dropped) return `${kept}.`;
  return `${kept}; ${count(bones.dropped, 'bone')} dropped (${bones.dropped === 1 ? 'it leaves' : 'they leave'} ` +
    'the new outline).';
}

/// The pins' part: `head`, and the pins dropped and why.
function pinsPart(head, outside, shared) {
  const dropped = outside + shared;
  if (!dropped) return `${head}.`;
  let reason;
  if (dropped === 1) {
    reason = outside ? 'its point is outside the new outline' : 'its point is on a vertex another pin holds';
  } else {
    reason = [outside ? `${outside} outside the new outline` : '',
              shared ? `${shared} on a vertex another pin holds` : ''].filter(Boolean).join(', ');
  }
  return `${head}; ${count(dropped, 'pin')} dropped (${reason}).`;
}
