// The robot's trail on the canvas, kept to a bounded number of points: a
// session left learning overnight must not grow the page's memory without
// end. When full, every other point is dropped, so the whole path stays
// drawn, only coarser where it is old.

export const TRAIL_MAX_POINTS = 2000;

export class BoundedTrail {
  constructor(maxPoints = TRAIL_MAX_POINTS) {
    if (!(maxPoints >= 2)) throw new RangeError('a trail keeps at least 2 points');
    this.maxPoints = maxPoints;
    this.points = [];
  }

  push(point) {
    this.points.push(point);
    if (this.points.length > this.maxPoints) {
      const last = this.points.length - 1;
      this.points = this.points.filter((_, index) => index % 2 === 0 || index === last);
    }
  }

  get length() {
    return this.points.length;
  }
}
