// Drawing a world: its walls, goal and start, the robot with its footprint
// and laser as the server describes them, trails and a replayed episode.
// The same code draws the small previews of the first view and the
// floorplan of the "new world" view.

import { beamAngleRad } from './placing.js';

/**
 * Where the world's metres land on a canvas: a uniform scale, y up; `px`
 * and `py` give a point's pixel, `toX` and `toY` the metres under a pixel.
 */
export function worldProjection(world, width, height, marginM = 0.5) {
  const [minX, minY] = [world.bounds_min[0] - marginM, world.bounds_min[1] - marginM];
  const [maxX, maxY] = [world.bounds_max[0] + marginM, world.bounds_max[1] + marginM];
  const scale = Math.min(width / (maxX - minX), height / (maxY - minY));
  // Centred, so a world of any aspect sits in the middle of the canvas.
  const offsetX = (width - (maxX - minX) * scale) / 2;
  const offsetY = (height - (maxY - minY) * scale) / 2;
  return {
    scale,
    px: (x) => offsetX + (x - minX) * scale,
    py: (y) => height - offsetY - (y - minY) * scale,
    toX: (px) => minX + (px - offsetX) / scale,
    toY: (py) => minY + (height - offsetY - py) / scale,
  };
}

function drawGoal(ctx, world, view) {
  drawGoalCircle(ctx, view, world.goal_center, world.goal_radius_m);
}

function drawGoalCircle(ctx, view, center, radiusM) {
  ctx.fillStyle = 'rgba(46,125,50,0.25)';
  ctx.strokeStyle = 'rgba(27,94,32,0.9)';
  ctx.lineWidth = 1.5;
  ctx.beginPath();
  ctx.arc(view.px(center[0]), view.py(center[1]), Math.max(radiusM * view.scale, 3), 0, 2 * Math.PI);
  ctx.fill();
  ctx.stroke();
}

function drawWalls(ctx, world, view, lineWidth) {
  ctx.strokeStyle = '#222';
  ctx.lineWidth = lineWidth;
  ctx.lineCap = 'round';
  ctx.beginPath();
  for (const [x1, y1, x2, y2] of world.walls) {
    ctx.moveTo(view.px(x1), view.py(y1));
    ctx.lineTo(view.px(x2), view.py(y2));
  }
  ctx.stroke();
}

function drawPath(ctx, view, points, style) {
  if (!points || points.length < 2) return;
  ctx.strokeStyle = style;
  ctx.lineWidth = 2;
  ctx.beginPath();
  ctx.moveTo(view.px(points[0][0]), view.py(points[0][1]));
  for (const [x, y] of points) ctx.lineTo(view.px(x), view.py(y));
  ctx.stroke();
}

/** The robot's footprint with an arrow for its heading; at least `minPx` long. */
function drawRobot(ctx, view, robotShape, pose, minPx = 0) {
  const [x, y, heading] = pose;
  const scale = Math.max(view.scale, minPx / robotShape.length_m);
  const halfLength = (robotShape.length_m / 2) * scale;
  const halfWidth = (robotShape.width_m / 2) * scale;
  ctx.save();
  ctx.translate(view.px(x), view.py(y));
  ctx.rotate(-heading);
  ctx.fillStyle = '#1565c0';
  ctx.fillRect(-halfLength, -halfWidth, 2 * halfLength, 2 * halfWidth);
  ctx.fillStyle = '#fff';
  ctx.beginPath();
  ctx.moveTo(halfLength * 0.9, 0);
  ctx.lineTo(halfLength * 0.2, -halfWidth * 0.55);
  ctx.lineTo(halfLength * 0.2, halfWidth * 0.55);
  ctx.fill();
  ctx.restore();
}

/** A small picture of a world for the first view: walls, start and goal. */
export function drawWorldPreview(canvas, world, robotShape) {
  const ctx = canvas.getContext('2d');
  const view = worldProjection(world, canvas.width, canvas.height, 0.3);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  drawGoal(ctx, world, view);
  drawWalls(ctx, world, view, 1.5);
  const start = [world.start[0], world.start[1], (world.start[2] * Math.PI) / 180];
  drawRobot(ctx, view, robotShape, start, 9);
}

/**
 * The live view: `scene` holds the world, the robot description from the
 * server (`robotShape`), the latest step (`robot`) and its laser readings
 * (`laser`, every `laserEvery`-th beam), the trails and a replay.
 */
export function drawWorldView(canvas, scene) {
  const { world, robotShape } = scene;
  const ctx = canvas.getContext('2d');
  const view = worldProjection(world, canvas.width, canvas.height);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  drawGoal(ctx, world, view);
  drawWalls(ctx, world, view, 3);
  drawPath(ctx, view, scene.lastTrail, 'rgba(120,120,160,0.45)');
  drawPath(ctx, view, scene.trail, 'rgba(21,101,192,0.8)');
  drawPath(ctx, view, scene.replay, 'rgba(230,81,0,0.9)');

  const robot = scene.robot;
  const pose = robot ? [robot.x_m, robot.y_m, robot.heading_rad] : [world.start[0], world.start[1], (world.start[2] * Math.PI) / 180];
  const [x, y, heading] = pose;
  if (robot && scene.laser.length) {
    ctx.strokeStyle = 'rgba(229,57,53,0.25)';
    ctx.lineWidth = 1;
    ctx.beginPath();
    const beams = robotShape.laser_beams;
    scene.laser.forEach((range, i) => {
      // Beam 0 on the right, as the server's scans are ordered.
      const angle = beamAngleRad(heading, i * scene.laserEvery, beams, robotShape.laser_field_of_view_deg);
      ctx.moveTo(view.px(x), view.py(y));
      ctx.lineTo(view.px(x + range * Math.cos(angle)), view.py(y + range * Math.sin(angle)));
    });
    ctx.stroke();
  }
  drawRobot(ctx, view, robotShape, pose);
  if (robot) {
    const arrowAngle = { forward: 0, backward: Math.PI, left: Math.PI / 2, right: -Math.PI / 2 };
    ctx.save();
    ctx.translate(view.px(x), view.py(y));
    ctx.rotate(-heading);
    for (const component of robot.components) {
      const a = arrowAngle[component.action];
      if (a === undefined) continue;
      const length = (0.3 + 0.6 * component.weight) * view.scale;
      ctx.strokeStyle = '#ef6c00';
      ctx.lineWidth = 2 + 3 * component.weight;
      ctx.beginPath();
      ctx.moveTo(0, 0);
      ctx.lineTo(length * Math.cos(a), -length * Math.sin(a));
      ctx.stroke();
    }
    ctx.restore();
    if (robot.state_id != null) {
      ctx.fillStyle = '#333';
      ctx.font = '13px system-ui';
      ctx.fillText(`state ${robot.state_id}`, view.px(x) + 12, view.py(y) - 12);
    }
  }
}

/**
 * The "new world" view: the picked floorplan faintly (`image`, covering
 * `sizeM` metres, centred), the walls the server traced, its route, the
 * laser scan at the start, the goal circle and the robot at the start.
 * Returns the projection, so a click can be turned back into metres.
 */
export function drawFloorplanPlacing(canvas, scene) {
  const { sizeM, image, walls, robotShape, start, goal, goalRadiusM, laser, route } = scene;
  const ctx = canvas.getContext('2d');
  const [halfW, halfH] = [sizeM[0] / 2, sizeM[1] / 2];
  const view = worldProjection({ bounds_min: [-halfW, -halfH], bounds_max: [halfW, halfH] }, canvas.width, canvas.height, 0.5);
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (image) {
    // What was picked, beneath what was traced from it, so the two compare.
    ctx.save();
    ctx.globalAlpha = 0.2;
    ctx.drawImage(image, view.px(-halfW), view.py(halfH), sizeM[0] * view.scale, sizeM[1] * view.scale);
    ctx.restore();
  }
  // The image's edge: where the start and goal may lie.
  ctx.strokeStyle = '#99a';
  ctx.lineWidth = 1;
  ctx.setLineDash([4, 4]);
  ctx.strokeRect(view.px(-halfW), view.py(halfH), sizeM[0] * view.scale, sizeM[1] * view.scale);
  ctx.setLineDash([]);
  if (goal) drawGoalCircle(ctx, view, goal, goalRadiusM);
  drawWalls(ctx, { walls: walls || [] }, view, 2);
  drawPath(ctx, view, route, 'rgba(230,81,0,0.9)');
  if (start) {
    const heading = (start[2] * Math.PI) / 180;
    if (laser && laser.ranges_m.length) {
      ctx.strokeStyle = 'rgba(229,57,53,0.35)';
      ctx.lineWidth = 1;
      ctx.beginPath();
      const beams = laser.ranges_m.length;
      // The laser sits ahead of the robot's centre, on its heading.
      const offset = laser.mount_offset_m || 0;
      const [lx, ly] = [start[0] + offset * Math.cos(heading), start[1] + offset * Math.sin(heading)];
      laser.ranges_m.forEach((range, i) => {
        const angle = beamAngleRad(heading, i, beams, laser.field_of_view_deg);
        ctx.moveTo(view.px(lx), view.py(ly));
        ctx.lineTo(view.px(lx + range * Math.cos(angle)), view.py(ly + range * Math.sin(angle)));
      });
      ctx.stroke();
    }
    drawRobot(ctx, view, robotShape, [start[0], start[1], heading], 10);
  }
  return view;
}
