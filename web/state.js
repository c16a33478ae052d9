// Undo/redo over snapshots of the pin set: each snapshot is an array of pins
// {vertex, rest: [x, y], target: [x, y]}, stored as deep copies.

const copy = (pins) => pins.map((p) => ({ vertex: p.vertex, rest: [...p.rest], target: [...p.target] }));

export class History {
  constructor(initial = []) {
    this.reset(initial);
  }

  /// Forgets everything and starts again from one snapshot.
  reset(initial = []) {
    this.past = [copy(initial)];
    this.future = [];
  }

  /// Records a new state; clears the redo list.
  push(pins) {
    this.past.push(copy(pins));
    this.future = [];
  }

  get canUndo() { return this.past.length > 1; }
  get canRedo() { return this.future.length > 0; }

  /// Returns the previous state (a copy), or null when there is none.
  undo() {
    if (!this.canUndo) return null;
    this.future.push(this.past.pop());
    return copy(this.past[this.past.length - 1]);
  }

  /// Returns the next state (a copy), or null when there is none.
  redo() {
    if (!this.canRedo) return null;
    const next = this.future.pop();
    this.past.push(next);
    return copy(next);
  }
}
