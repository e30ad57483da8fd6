//! Random secrets (session ids, API tokens) and the hashes under which they are stored.
//!
//! Both are high-entropy random values, so a plain SHA-256 is the right storage hash: nothing
//! to brute-force, and lookup by hash stays a single indexed query.

use rand::RngCore;
use rand::rngs::OsRng;
use sha2::{Digest, Sha256};

/// Prefix that makes Cairn tokens recognisable to secret scanners.
pub const TOKEN_PREFIX: &str = "cairn_";

/// A new session id: 128 random bits, hex-encoded.
pub fn new_session_id() -> String {
    let mut bytes = [0u8; 16];
    OsRng.fill_bytes(&mut bytes);
    hex::encode(bytes)
}

/// A new API token: the prefix and 256 random bits, hex-encoded.
pub fn new_api_token() -> String {
    let mut bytes = [0u8; 32];
    OsRng.fill_bytes(&mut bytes);
    format!("{TOKEN_PREFIX}{}", hex::encode(bytes))
}

/// A new random password for generated accounts: 20 characters from an unambiguous alphabet
/// (about 110 bits).
pub fn new_password() -> String {
    const ALPHABET: &[u8] = b"abcdefghjkmnpqrstuvwxyzABCDEFGHJKLMNPQRSTUVWXYZ23456789";
    let mut bytes = [0u8; 20];
    OsRng.fill_bytes(&mut bytes);
    bytes.iter().map(|b| ALPHABET[usize::from(*b) % ALPHABET.len()] as char).collect()
}

/// The stored form of a secret: hex SHA-256.
pub fn storage_hash(secret: &str) -> String {
    hex::encode(Sha256::digest(secret.as_bytes()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_128_bit_and_distinct() {
        let a = new_session_id();
        assert_eq!(a.len(), 32);
        assert!(a.chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, new_session_id());
    }

    #[test]
    fn storage_hash_is_sha256() {
        // Reference value from `printf abc | sha256sum`.
        assert_eq!(storage_hash("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
    }

    #[test]
    fn tokens_and_passwords_have_their_shape() {
        assert!(new_api_token().starts_with(TOKEN_PREFIX));
        assert_eq!(new_api_token().len(), TOKEN_PREFIX.len() + 64);
        assert_eq!(new_password().len(), 20);
    }
}
