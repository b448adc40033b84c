//! Session tokens: a random secret handed out once at creation. Only its
//! SHA-256 is stored, so a copy of the database opens no session.

use axum::http::header::AUTHORIZATION;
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
