// The live store: latest message per topic, a short tip trail, health, counters, fed by SSE.

const TRAIL_SECONDS = 8;

export class LiveStore {
  constructor() {
    this.latest = {};
    this.health = {};
    this.counters = { topics: {} };
    this.trail = [];          // [{t, p}] of recent tips, mocap mm
    this.tcpPath = [];        // robot tool path of the current run, as the gateway reports it
    this.listeners = new Set();
    this.connected = false;
  }

  onChange(listener) { this.listeners.add(listener); }

  connect() {
    const source = new EventSource("/api/events");
    source.addEventListener("open", () => { this.connected = true; this.emit("connection"); });
    source.addEventListener("error", () => { this.connected = false; this.emit("connection"); });
    source.addEventListener("snapshot", (e) => {
      const snapshot = JSON.parse(e.data);
      this.health = snapshot.health;
      this.counters = snapshot.counters;
      for (const [topic, message] of Object.entries(snapshot.latest)) this.take(topic, message);
      this.emit("snapshot");
    });
    source.addEventListener("health", (e) => { this.health = JSON.parse(e.data); this.emit("health"); });
    source.addEventListener("counters", (e) => { this.counters = JSON.parse(e.data); this.emit("counters"); });
    for (const topic of ["capture_status", "tracker_status", "mocap_frames", "mocap_models", "tip_pose",
                         "user_frame", "calibration_acquisition", "recording", "plan_announcements",
                         "robot_state", "robot_tcp", "pen_trace"]) {
      source.addEventListener(topic, (e) => { this.take(topic, JSON.parse(e.data)); this.emit(topic); });
    }
    this.source = source;
  }

  take(topic, message) {
    this.latest[topic] = message;
    if (topic === "tip_pose") {
      const now = performance.now() / 1000;
      this.trail.push({ t: now, p: message.tip_mm });
      while (this.trail.length && this.trail[0].t < now - TRAIL_SECONDS) this.trail.shift();
    } else if (topic === "robot_tcp") {
      this.tcpPath.push(message.position_mm);
      if (this.tcpPath.length > 20000) this.tcpPath.splice(0, this.tcpPath.length - 20000);
    } else if (topic === "pen_trace") {
      this.tcpPath = []; // the run is over: its whole path comes with the trace
    }
  }

  emit(what) { for (const listener of this.listeners) listener(what); }
}
