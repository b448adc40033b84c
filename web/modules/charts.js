// The learning charts (steps, minutes, reward, states per episode) and the
// Q-values of the robot's current state.

function drawSeries(canvas, title, values, color, digits = 0) {
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = '#333';
  ctx.font = '12px system-ui';
  ctx.fillText(title, 6, 14);
  if (!values.length) return;
  const min = Math.min(0, ...values);
  const max = Math.max(1, ...values);
  const left = 36, top = 22, width = canvas.width - left - 8, height = canvas.height - top - 18;
  ctx.fillStyle = '#555';
  ctx.fillText(max.toFixed(digits), 2, top + 8);
  ctx.fillText(min.toFixed(digits), 2, top + height);
  ctx.strokeStyle = color;
  ctx.lineWidth = 2;
  ctx.beginPath();
  values.forEach((v, i) => {
    const cx = left + (values.length === 1 ? width / 2 : (i * width) / (values.length - 1));
    const cy = top + height - ((v - min) / (max - min)) * height;
    if (i === 0) ctx.moveTo(cx, cy); else ctx.lineTo(cx, cy);
  });
  ctx.stroke();
  ctx.fillStyle = '#555';
  ctx.fillText(`episode 1 … ${values.length}`, left, canvas.height - 3);
}

/** Redraws the four learning charts from the episode summaries. */
export function drawLearningCharts(canvases, episodes) {
  const ended = episodes.filter((e) => e.status !== 'running');
  drawSeries(canvases.steps, 'steps per episode', ended.map((e) => e.steps), '#1565c0');
  // The paper's Figure 3 plots each episode's duration in minutes.
  drawSeries(canvases.duration, 'duration per episode, simulated minutes (Figure 3)', ended.map((e) => e.sim_seconds / 60), '#00838f', 1);
  drawSeries(canvases.reward, 'total reward', ended.map((e) => e.total_reward), '#2e7d32');
  let states = 0;
  drawSeries(canvases.states, 'states created (cumulative)', ended.map((e) => (states += e.states_created)), '#6a1b9a');
}

/** Draws one state's Q-values as bars (nothing when `q` is null). */
export function drawQValues(canvas, q) {
  const ctx = canvas.getContext('2d');
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!q) return;
  const entries = ['forward', 'backward', 'left', 'right'].map((a) => [a, q[a]]);
  const extent = Math.max(1, ...entries.map(([, value]) => Math.abs(value)));
  // Bars to the right of the labels, around a zero in the middle of what is left.
  const labelWidth = 120;
  const half = (canvas.width - labelWidth) / 2 - 6;
  const zero = labelWidth + half;
  ctx.fillStyle = '#bbb';
  ctx.fillRect(zero, 4, 1, canvas.height - 8);
  entries.forEach(([action, value], i) => {
    const y = 8 + i * 27;
    const w = (value / extent) * half;
    ctx.fillStyle = value >= 0 ? '#66bb6a' : '#ef5350';
    ctx.fillRect(w >= 0 ? zero : zero + w, y, Math.abs(w), 18);
    ctx.fillStyle = '#333';
    ctx.font = '12px system-ui';
    ctx.fillText(`${action} ${value.toFixed(1)}`, 4, y + 13);
  });
}
