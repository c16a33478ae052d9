// Runs one asynchronous job at a time and keeps only the newest request:
// requests made while a run is in flight are folded into a single further
// run, which reads the page's state as it is by then. So a slow server never
// builds up a queue, and what is drawn last is what was asked for last.

export class Latest {
  /// `work` is an async function that reads the current state itself;
  /// `onError(err)` receives whatever it throws (the requests made meanwhile
  /// are dropped then; those that `onError` itself makes are run).
  constructor(work, onError) {
    this.work = work;
    this.onError = onError;
    this.busy = false;
    this.dirty = false;
  }

  get idle() { return !this.busy && !this.dirty; }

  /// Asks for a run. The call that starts the runs resolves when they have
  /// all finished; a call made while they go on resolves at once, its
  /// request being folded into the next run.
  async request() {
    this.dirty = true;
    if (this.busy) return;
    this.busy = true;
    try {
      while (this.dirty) {
        this.dirty = false;
        try {
          await this.work();
        } catch (err) {
          this.dirty = false;
          this.onError(err);
        }
      }
    } finally {
      this.busy = false;
    }
  }
}
