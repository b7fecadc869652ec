// The floorplan minimap: a 2D canvas of room polygons, doors and windows (world metres, x right,
// y up) with a marker at the viewer's position. The same canvas is a texture in VR.

const PAD = 14;

export class Minimap {
  constructor(canvas, floorplan, nodes) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.floorplan = floorplan;
    this.nodes = nodes;
    const pts = [];
    for (const room of floorplan.rooms) pts.push(...room.polygon);
    for (const op of floorplan.openings) pts.push(...op.segment);
    for (const n of nodes) pts.push(n.position);
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
    this.min = [Math.min(...xs), Math.min(...ys)];
    const span = Math.max(Math.max(...xs) - this.min[0], Math.max(...ys) - this.min[1], 1e-6);
    this.scale = (Math.min(canvas.width, canvas.height) - 2 * PAD) / span;
    this.marker = { x: 0, y: 0, heading: 0 };
    this.onDraw = null;
  }

  // World (x, y) -> canvas pixels; y flipped so +y points up the screen.
  toCanvas(p) {
    return [PAD + (p[0] - this.min[0]) * this.scale,
            this.canvas.height - PAD - (p[1] - this.min[1]) * this.scale];
  }

  draw(position, heading) {
    const { ctx, canvas } = this;
    ctx.clearRect(0, 0, canvas.width, canvas.height);
    ctx.lineJoin = 'round';
    for (const room of this.floorplan.rooms) {
      ctx.beginPath();
      room.polygon.forEach((p, i) => { const [x, y] = this.toCanvas(p); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
      ctx.closePath();
      ctx.fillStyle = 'rgba(90, 160, 90, 0.35)';
      ctx.fill();
      ctx.strokeStyle = '#9c9';
      ctx.lineWidth = 1.5;
      ctx.stroke();
    }
    for (const poly of this.floorplan.clutter || []) { // furniture footprints, if the export has them
      ctx.beginPath();
      poly.forEach((p, i) => { const [x, y] = this.toCanvas(p); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
      ctx.closePath();
      ctx.fillStyle = 'rgba(200, 70, 70, 0.45)';
      ctx.fill();
    }
    for (const op of this.floorplan.openings) {
      const [a, b] = op.segment.map((p) => this.toCanvas(p));
      ctx.beginPath();
      ctx.moveTo(a[0], a[1]);
      ctx.lineTo(b[0], b[1]);
      ctx.strokeStyle = op.kind === 'door' ? '#ff8c00' : '#4aa3ff';
      ctx.lineWidth = 4;
      ctx.stroke();
    }
    ctx.fillStyle = '#ddd';
    for (const n of this.nodes) {
      const [x, y] = this.toCanvas(n.position);
      ctx.beginPath();
      ctx.arc(x, y, 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
    // The marker: a dot and a wedge along the viewing direction (heading = world yaw, CCW from +x).
    const [x, y] = this.toCanvas(position);
    ctx.fillStyle = 'rgba(255, 60, 60, 0.45)';
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.arc(x, y, 22, -heading - 0.5, -heading + 0.5);
    ctx.closePath();
    ctx.fill();
    ctx.fillStyle = '#ff3c3c';
    ctx.beginPath();
    ctx.arc(x, y, 6, 0, 2 * Math.PI);
    ctx.fill();
    this.marker = { x, y, heading };
    if (this.onDraw) this.onDraw();
  }
}
