//! Session tokens: a random secret handed out once at creation. Only its
//! SHA-256 is stored, so a copy of the database opens no session, and a
//! presented token's hash is compared with the stored one in constant time.
//! Also the server's access policy: the optional admin key that guards
//! session creation, and the origins allowed to open its WebSockets.

use axum::http::header::{AUTHORIZATION, HOST, ORIGIN};
use axum::http::HeaderMap;
use rand::Rng;
use sha2::{Digest, Sha256};

/// Lower-case hex of `bytes`.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|byte| format!("{byte:02x}")).collect()
}

/// A fresh session token: 32 random bytes, hex.
pub fn new_token() -> String {
    let bytes: [u8; 32] = rand::rng().random();
    hex(&bytes)
}

/// A fresh session id: 8 random bytes, hex (ids are not secrets).
pub fn new_session_id() -> String {
    let bytes: [u8; 8] = rand::rng().random();
    hex(&bytes)
}

/// The SHA-256 of a token, hex, as stored.
pub fn token_sha256(token: &str) -> String {
    hex(&Sha256::digest(token.as_bytes()))
}

/// The watch token of a session: lets a socket follow the session without
/// speaking to it. Derived from the stored hash, so it survives restarts and
/// needs no column of its own (whoever holds the database may watch anyway).
pub fn watch_token(token_sha256_hex: &str) -> String {
    hex(&Sha256::digest(
        format!("watch:{token_sha256_hex}").as_bytes(),
    ))
}

/// The bearer token of a request's `Authorization` header, if any.
pub fn bearer_token(headers: &HeaderMap) -> Option<&str> {
    let value = headers.get(AUTHORIZATION)?.to_str().ok()?;
    let (scheme, token) = value.split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| token.trim())
        .filter(|token| !token.is_empty())
}

/// Whether `a` and `b` are equal, in a time that depends on their lengths
/// only, never on where they first differ (so a timing cannot guess a
/// secret byte by byte).
pub fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let difference = a
        .iter()
        .zip(b)
        .fold(0u8, |acc, (x, y)| acc | std::hint::black_box(x ^ y));
    difference == 0
}

/// The header that carries the admin key.
pub const ADMIN_KEY_HEADER: &str = "x-admin-key";

/// Who may create sessions and which pages may open the sockets.
#[derive(Clone, Debug, Default)]
pub struct AccessPolicy {
    /// SHA-256 (hex) of the admin key; `None`: anyone may create sessions,
    /// the right default on localhost.
    admin_key_sha256: Option<String>,
    /// Origins, besides the server's own, whose pages may open `/ws` and
    /// `/listen`, as `scheme://host[:port]`, lower case.
    allowed_origins: Vec<String>,
}

impl AccessPolicy {
    /// A policy with an optional admin key and extra allowed origins. An
    /// empty key counts as none.
    pub fn new(admin_key: Option<&str>, allowed_origins: &[String]) -> AccessPolicy {
        AccessPolicy {
            admin_key_sha256: admin_key.filter(|k| !k.is_empty()).map(token_sha256),
            allowed_origins: allowed_origins
                .iter()
                .map(|origin| normalized_origin(origin))
                .filter(|origin| !origin.is_empty())
                .collect(),
        }
    }

    /// Whether creating a session needs the admin key.
    pub fn requires_admin_key(&self) -> bool {
        self.admin_key_sha256.is_some()
    }

    /// Whether `headers` carry the admin key, when one is set.
    pub fn admits_session_creation(&self, headers: &HeaderMap) -> bool {
        let Some(expected) = &self.admin_key_sha256 else {
            return true;
        };
        let presented = headers
            .get(ADMIN_KEY_HEADER)
            .and_then(|value| value.to_str().ok())
            .map(|key| token_sha256(key.trim()))
            .unwrap_or_default();
        constant_time_eq(presented.as_bytes(), expected.as_bytes())
    }

    /// Whether a WebSocket upgrade with these headers may proceed: no
    /// `Origin` (not a browser, which cannot be made to send someone
    /// else's token), the server's own origin (same host and port as the
    /// `Host` it was reached by), or a configured one. This stops another
    /// site's page from opening a teacher's socket with a token it found.
    pub fn admits_origin(&self, headers: &HeaderMap) -> bool {
        let Some(origin) = headers.get(ORIGIN) else {
            return true;
        };
        let Ok(origin) = origin.to_str() else {
            return false;
        };
        let origin = normalized_origin(origin);
        if self.allowed_origins.contains(&origin) {
            return true;
        }
        let host = headers
            .get(HOST)
            .and_then(|value| value.to_str().ok())
            .map(str::to_ascii_lowercase);
        let origin_host = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"));
        matches!((origin_host, host), (Some(o), Some(h)) if o == h)
    }
}

/// `scheme://host[:port]` in lower case without a trailing slash.
fn normalized_origin(origin: &str) -> String {
    origin.trim().trim_end_matches('/').to_ascii_lowercase()
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    #[test]
    fn tokens_are_long_random_and_hashed_to_hex() {
        let first = new_token();
        assert_eq!(first.len(), 64);
        assert_ne!(first, new_token());
        // SHA-256 of "abc", from FIPS 180-2.
        assert_eq!(
            token_sha256("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn constant_time_eq_is_equality() {
        assert!(constant_time_eq(b"", b""));
        assert!(constant_time_eq(b"abc", b"abc"));
        assert!(!constant_time_eq(b"abc", b"abd"));
        assert!(!constant_time_eq(b"abc", b"xbc"));
        assert!(!constant_time_eq(b"abc", b"abcd"));
    }

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut headers = HeaderMap::new();
        for (name, value) in pairs {
            headers.insert(*name, HeaderValue::from_static(value));
        }
        headers
    }

    #[test]
    fn the_admin_key_guards_session_creation_only_when_set() {
        let open = AccessPolicy::new(None, &[]);
        assert!(!open.requires_admin_key());
        assert!(open.admits_session_creation(&headers(&[])));
        assert!(!AccessPolicy::new(Some(""), &[]).requires_admin_key());

        let guarded = AccessPolicy::new(Some("k3y"), &[]);
        assert!(guarded.requires_admin_key());
        assert!(!guarded.admits_session_creation(&headers(&[])));
        assert!(!guarded.admits_session_creation(&headers(&[("x-admin-key", "k3")])));
        assert!(!guarded.admits_session_creation(&headers(&[("x-admin-key", "")])));
        assert!(guarded.admits_session_creation(&headers(&[("x-admin-key", "k3y")])));
    }

    #[test]
    fn sockets_admit_no_origin_the_servers_own_and_configured_ones() {
        let policy = AccessPolicy::new(
            None,
            &["https://Teach.Example.org/".to_string(), String::new()],
        );
        assert!(policy.admits_origin(&headers(&[("host", "127.0.0.1:8080")])));
        assert!(policy.admits_origin(&headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:8080")
        ])));
        assert!(policy.admits_origin(&headers(&[
            ("host", "robot.local:443"),
            ("origin", "https://robot.local:443")
        ])));
        assert!(policy.admits_origin(&headers(&[
            ("host", "10.0.0.5:8080"),
            ("origin", "https://teach.example.org")
        ])));
        // Another site, another port, or no Host to compare with.
        assert!(!policy.admits_origin(&headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://evil.example")
        ])));
        assert!(!policy.admits_origin(&headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:9999")
        ])));
        assert!(!policy.admits_origin(&headers(&[("origin", "http://127.0.0.1:8080")])));
        assert!(!policy.admits_origin(&headers(&[("host", "127.0.0.1:8080"), ("origin", "null")])));
    }

    #[test]
    fn the_bearer_token_is_read_from_the_authorization_header() {
        let mut headers = HeaderMap::new();
        assert_eq!(bearer_token(&headers), None);
        headers.insert(AUTHORIZATION, HeaderValue::from_static("Bearer s3cret"));
        assert_eq!(bearer_token(&headers), Some("s3cret"));
        headers.insert(AUTHORIZATION, HeaderValue::from_static("Basic s3cret"));
        assert_eq!(bearer_token(&headers), None);
        headers.insert(AUTHORIZATION, HeaderValue::from_static("Bearer "));
        assert_eq!(bearer_token(&headers), None);
    }
}
