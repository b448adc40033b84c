// The page's REST calls. Every answer is read as text first, so a body that
// is not JSON (a proxy's HTML "502 Bad Gateway", a truncated answer) becomes
// a message the page shows, never an exception thrown out of a parser.

/** An answer that was not a success, with what the page can tell a person. */
export class ApiError extends Error {
  constructor(message, status, code) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.code = code;
  }
}

/**
 * What to tell a person of a failed answer: the server's own message when
 * the body is teachbot's JSON error, otherwise the status and the start of
 * whatever text came (tags stripped, so an HTML error page reads as words).
 */
export function errorMessage(status, statusText, text) {
  const parsed = parseJson(text);
  if (parsed.ok && parsed.value && parsed.value.error && typeof parsed.value.error.message === 'string') {
    return { message: parsed.value.error.message, code: parsed.value.error.code || null };
  }
  const words = (text || '').replace(/<[^>]*>/g, ' ').replace(/\s+/g, ' ').trim().slice(0, 160);
  const head = `the server answered ${status}${statusText ? ` ${statusText}` : ''}`;
  return { message: words && words !== `${status} ${statusText}`.trim() ? `${head}: ${words}` : head, code: null };
}

/** `JSON.parse` without throwing: `{ok, value}`. */
export function parseJson(text) {
  if (!text) return { ok: true, value: null };
  try {
    return { ok: true, value: JSON.parse(text) };
  } catch {
    return { ok: false, value: null };
  }
}

/** Called when the server cannot be reached at all (set by the page). */
let onUnreachable = () => {};
export function whenUnreachable(callback) {
  onUnreachable = callback;
}

/**
 * One request: `body` is sent as JSON when given; `token` as a bearer token;
 * `headers` added. Resolves to the parsed JSON body; rejects with ApiError.
 */
export async function api(method, path, { body, token, headers = {} } = {}) {
  const sent = { ...headers };
  if (body !== undefined) sent['content-type'] = 'application/json';
  if (token) sent.authorization = `Bearer ${token}`;
  let response;
  try {
    response = await fetch(path, { method, headers: sent, body: body === undefined ? undefined : JSON.stringify(body) });
  } catch {
    onUnreachable();
    throw new ApiError('the server is unreachable', 0, 'unreachable');
  }
  let text;
  try {
    text = await response.text();
  } catch {
    throw new ApiError(`the answer to ${method} ${path} broke off`, response.status, 'broken_answer');
  }
  if (!response.ok) {
    const { message, code } = errorMessage(response.status, response.statusText, text);
    throw new ApiError(message, response.status, code);
  }
  const parsed = parseJson(text);
  if (!parsed.ok) {
    throw new ApiError(`the server's answer to ${method} ${path} is not JSON`, response.status, 'not_json');
  }
  return parsed.value;
}
