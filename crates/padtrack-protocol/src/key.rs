//! Pre-shared keys: the secret that authenticates robot command frames
//! ([`crate::link`]) and, optionally, pose datagrams ([`crate::datagram`]).
//!
//! A key is 32 random bytes used as an HMAC-SHA-256 key (RFC 2104,
//! FIPS 198-1). Every authenticated message carries the first 8 bytes of
//!
//! ```text
//! tag = HMAC-SHA-256(key, label ‖ message)[0..8]
//! ```
//!
//! where `label` is an ASCII constant naming the format (`padtrack/link/2`
//! for command frames, `padtrack/pose/1` for pose datagrams), so a tag made
//! for one format is never valid for the other even under the same key.
//! Truncation to 64 bits is allowed by RFC 2104 §5 and NIST SP 800-107
//! (at least 32 bits): a forger who cannot see the key succeeds with
//! probability 2⁻⁶⁴ per attempt. Tags are compared in constant time.
//!
//! Key files (`padtrack keygen --out FILE`) are text: `#` comment lines and
//! one line of 64 hexadecimal digits, created with mode 0600. A key file is
//! read only when it is a regular file of at most [`MAX_KEY_FILE_BYTES`]
//! that no other user can read (group and world permission bits clear,
//! as ssh demands of private keys); anything else is an error that names
//! the file.

use std::io::{Read, Write};
use std::path::Path;

use hmac::{KeyInit, Mac};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Bytes of key material.
pub const KEY_BYTES: usize = 32;
/// Bytes of the truncated tag every authenticated message carries.
pub const TAG_BYTES: usize = 8;
/// Largest key file read, bytes (a key file is under 200).
pub const MAX_KEY_FILE_BYTES: u64 = 4096;
/// Permission bits a key file must not have: any access by group or others.
pub const FORBIDDEN_KEY_MODE_BITS: u32 = 0o077;
/// Mode a new key file is created with.
pub const KEY_FILE_MODE: u32 = 0o600;
/// First line of a key file written by [`LinkKey::write_new`].
const KEY_FILE_HEADER: &str =
    "# padtrack pre-shared key: HMAC-SHA-256, 256 bits (docs/protocol.md). Keep it secret.";
/// Label of the key id (a short public fingerprint for logs).
const KEY_ID_LABEL: &[u8] = b"padtrack/key-id";

type HmacSha256 = hmac::Hmac<Sha256>;

/// A pre-shared key, with its HMAC state keyed once (the inner and outer
/// pads already hashed, so each tag costs two SHA-256 compressions).
#[derive(Clone)]
pub struct LinkKey {
    bytes: [u8; KEY_BYTES],
    keyed: HmacSha256,
}

impl std::fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        // Never the key itself: only its public fingerprint.
        write!(f, "LinkKey(id {})", self.id())
    }
}

impl PartialEq for LinkKey {
    fn eq(&self, other: &Self) -> bool {
        self.bytes == other.bytes
    }
}

impl Eq for LinkKey {}

fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(out, "{b:02x}");
    }
    out
}

/// Fills `buffer` from the operating system's random number generator.
pub fn os_random(buffer: &mut [u8]) -> Result<()> {
    getrandom::fill(buffer).map_err(|e| {
        Error::Key(format!(
            "the operating system's random number generator failed: {e}"
        ))
    })
}

/// A random u64 from the operating system.
pub fn os_random_u64() -> Result<u64> {
    let mut bytes = [0u8; 8];
    os_random(&mut bytes)?;
    Ok(u64::from_le_bytes(bytes))
}

impl LinkKey {
    /// A key from its 32 bytes.
    pub fn from_bytes(bytes: [u8; KEY_BYTES]) -> Self {
        // HMAC takes keys of any length: this cannot fail.
        let keyed = <HmacSha256 as KeyInit>::new_from_slice(&bytes)
            .unwrap_or_else(|_| unreachable!("HMAC accepts any key length"));
        Self { bytes, keyed }
    }

    /// A fresh key from the operating system's random number generator.
    pub fn generate() -> Result<Self> {
        let mut bytes = [0u8; KEY_BYTES];
        os_random(&mut bytes)?;
        Ok(Self::from_bytes(bytes))
    }

    /// The key's bytes (for firmware provisioning and test vectors).
    pub fn bytes(&self) -> &[u8; KEY_BYTES] {
        &self.bytes
    }

    /// A public fingerprint (8 hex digits of SHA-256 over a label and the
    /// key) that lets two ends check they hold the same key.
    pub fn id(&self) -> String {
        let digest = Sha256::new()
            .chain_update(KEY_ID_LABEL)
            .chain_update(self.bytes)
            .finalize();
        hex(&digest[..4])
    }

    /// The truncated tag of `label ‖ parts…`.
    pub fn tag(&self, label: &[u8], parts: &[&[u8]]) -> [u8; TAG_BYTES] {
        let mut mac = self.keyed.clone();
        mac.update(label);
        for part in parts {
            mac.update(part);
        }
        let full = mac.finalize().into_bytes();
        let mut tag = [0u8; TAG_BYTES];
        tag.copy_from_slice(&full[..TAG_BYTES]);
        tag
    }

    /// Whether `tag` is the truncated tag of `label ‖ parts…` (constant time).
    pub fn verify(&self, label: &[u8], parts: &[&[u8]], tag: &[u8]) -> bool {
        if tag.len() != TAG_BYTES {
            return false;
        }
        let mut mac = self.keyed.clone();
        mac.update(label);
        for part in parts {
            mac.update(part);
        }
        mac.verify_truncated_left(tag).is_ok()
    }

    /// Parses key-file text; `source_name` is named in every error.
    pub fn parse(text: &str, source_name: &str) -> Result<Self> {
        let mut lines = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'));
        let Some(line) = lines.next() else {
            return Err(Error::Key(format!(
                "{source_name}: no key in the file (expected one line of {} hex digits; make one with `padtrack keygen --out FILE`)",
                2 * KEY_BYTES
            )));
        };
        if lines.next().is_some() {
            return Err(Error::Key(format!("{source_name}: more than one key line")));
        }
        if line.len() != 2 * KEY_BYTES || !line.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(Error::Key(format!(
                "{source_name}: the key line is not {} hex digits ({} characters)",
                2 * KEY_BYTES,
                line.chars().count()
            )));
        }
        let mut bytes = [0u8; KEY_BYTES];
        for (i, byte) in bytes.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&line[2 * i..2 * i + 2], 16)
                .map_err(|e| Error::Key(format!("{source_name}: {e}")))?;
        }
        Ok(Self::from_bytes(bytes))
    }

    /// The key-file text: a comment line and the key in hex.
    pub fn to_file_text(&self) -> String {
        format!("{KEY_FILE_HEADER}\n{}\n", hex(&self.bytes))
    }

    /// Reads a key file: a regular file of at most [`MAX_KEY_FILE_BYTES`]
    /// that neither group nor others may access.
    pub fn load(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let io = |what: &str, e: std::io::Error| Error::io(format!("key file {name}: {what}"), e);
        // Look before opening: opening a FIFO would block.
        let metadata = std::fs::metadata(path).map_err(|e| io("cannot be read", e))?;
        check_key_metadata(&name, &metadata)?;
        let mut file = std::fs::File::open(path).map_err(|e| io("cannot be opened", e))?;
        // And again on what was opened, in case the path changed meanwhile.
        let opened = file.metadata().map_err(|e| io("cannot be examined", e))?;
        check_key_metadata(&name, &opened)?;
        let mut text = String::new();
        (&mut file)
            .take(MAX_KEY_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(|e| io("is not readable text", e))?;
        if text.len() as u64 > MAX_KEY_FILE_BYTES {
            return Err(Error::Key(format!(
                "{name}: larger than {MAX_KEY_FILE_BYTES} bytes: not a key file"
            )));
        }
        Self::parse(&text, &name)
    }

    /// Writes the key to a new file with mode 0600. An existing file is an
    /// error unless `overwrite`; then it is replaced atomically (written
    /// beside it and renamed), never rewritten in place with its old mode.
    pub fn write_new(&self, path: &Path, overwrite: bool) -> Result<()> {
        let name = path.display().to_string();
        if !overwrite && std::fs::symlink_metadata(path).is_ok() {
            return Err(Error::Key(format!(
                "{name} exists; refusing to overwrite it (give --force to replace the key)"
            )));
        }
        let target = if overwrite {
            let file_name = path
                .file_name()
                .ok_or_else(|| Error::Key(format!("{name}: not a file name")))?;
            let mut temp_name = std::ffi::OsString::from(".");
            temp_name.push(file_name);
            temp_name.push(format!(".{}.tmp", std::process::id()));
            path.with_file_name(temp_name)
        } else {
            path.to_path_buf()
        };
        let mut options = std::fs::OpenOptions::new();
        options.write(true).create_new(true);
        #[cfg(unix)]
        {
            use std::os::unix::fs::OpenOptionsExt;
            options.mode(KEY_FILE_MODE);
        }
        let written = options
            .open(&target)
            .and_then(|mut file| {
                file.write_all(self.to_file_text().as_bytes())?;
                file.sync_all()
            })
            .map_err(|e| Error::io(format!("writing the key file {}", target.display()), e));
        if let Err(e) = written {
            if overwrite {
                let _ = std::fs::remove_file(&target);
            }
            return Err(e);
        }
        if overwrite {
            std::fs::rename(&target, path).map_err(|e| {
                let _ = std::fs::remove_file(&target);
                Error::io(format!("replacing the key file {name}"), e)
            })?;
        }
        Ok(())
    }
}

fn check_key_metadata(name: &str, metadata: &std::fs::Metadata) -> Result<()> {
    if !metadata.is_file() {
        return Err(Error::Key(format!(
            "{name}: not a regular file (a key file is a small text file made by `padtrack keygen`)"
        )));
    }
    if metadata.len() > MAX_KEY_FILE_BYTES {
        return Err(Error::Key(format!(
            "{name}: {} bytes, larger than {MAX_KEY_FILE_BYTES}: not a key file",
            metadata.len()
        )));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = metadata.permissions().mode() & 0o777;
        if mode & FORBIDDEN_KEY_MODE_BITS != 0 {
            return Err(Error::Key(format!(
                "{name}: mode {mode:04o} lets other users read the key; run `chmod 600 {name}`"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key() -> LinkKey {
        let mut bytes = [0u8; KEY_BYTES];
        for (i, b) in bytes.iter_mut().enumerate() {
            *b = i as u8;
        }
        LinkKey::from_bytes(bytes)
    }

    /// RFC 4231 test case 2 (key "Jefe"): HMAC-SHA-256 itself, through the
    /// same keyed-state path, truncated to the first 8 bytes.
    #[test]
    fn tags_are_truncated_hmac_sha256_rfc4231() {
        let jefe = <HmacSha256 as KeyInit>::new_from_slice(b"Jefe").unwrap();
        let k = LinkKey {
            bytes: [0; KEY_BYTES],
            keyed: jefe,
        };
        let tag = k.tag(b"what do ya want ", &[b"for nothing?"]);
        assert_eq!(hex(&tag), "5bdcc146bf60754e");
        assert!(k.verify(b"what do ya want ", &[b"for nothing?"], &tag));
    }

    #[test]
    fn verification_rejects_any_change() {
        let k = key();
        let tag = k.tag(b"label", &[b"message"]);
        assert!(k.verify(b"label", &[b"message"], &tag));
        assert!(!k.verify(b"label", &[b"messagf"], &tag));
        assert!(!k.verify(b"lab3l", &[b"message"], &tag));
        let mut bad = tag;
        bad[7] ^= 1;
        assert!(!k.verify(b"label", &[b"message"], &bad));
        assert!(!k.verify(b"label", &[b"message"], &tag[..7]));
        let other = LinkKey::from_bytes([9; KEY_BYTES]);
        assert!(!other.verify(b"label", &[b"message"], &tag));
    }

    #[test]
    fn key_text_round_trips_and_bad_text_is_named() {
        let k = key();
        let text = k.to_file_text();
        assert!(text.starts_with('#'));
        assert_eq!(LinkKey::parse(&text, "k").unwrap(), k);
        for (bad, why) in [
            ("", "no key"),
            ("# only a comment\n", "no key"),
            ("abcd\n", "64 hex digits"),
            (&"zz".repeat(32), "64 hex digits"),
            (
                &format!("{}\n{}\n", "00".repeat(32), "11".repeat(32)),
                "more than one",
            ),
        ] {
            let msg = LinkKey::parse(bad, "my.key").unwrap_err().to_string();
            assert!(
                msg.contains("my.key") && msg.contains(why),
                "{bad:?}: {msg}"
            );
        }
        assert!(!format!("{k:?}").contains(&hex(k.bytes())));
    }

    #[cfg(unix)]
    #[test]
    fn key_files_are_private_regular_and_small() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("link.key");
        let k = LinkKey::generate().unwrap();
        k.write_new(&path, false).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(LinkKey::load(&path).unwrap(), k);

        let again = k.write_new(&path, false).unwrap_err().to_string();
        assert!(again.contains("--force"), "{again}");
        // Replacing a world-readable file leaves a private one.
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let msg = LinkKey::load(&path).unwrap_err().to_string();
        assert!(msg.contains("0644") && msg.contains("chmod 600"), "{msg}");
        let fresh = LinkKey::generate().unwrap();
        fresh.write_new(&path, true).unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        assert_eq!(LinkKey::load(&path).unwrap(), fresh);

        let msg = LinkKey::load(dir.path()).unwrap_err().to_string();
        assert!(msg.contains("not a regular file"), "{msg}");
        let msg = LinkKey::load(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("/dev/zero") && msg.contains("not a regular file"),
            "{msg}"
        );
        let big = dir.path().join("big.key");
        std::fs::write(&big, vec![b'#'; 5000]).unwrap();
        std::fs::set_permissions(&big, std::fs::Permissions::from_mode(0o600)).unwrap();
        let msg = LinkKey::load(&big).unwrap_err().to_string();
        assert!(msg.contains("larger than"), "{msg}");
        let msg = LinkKey::load(&dir.path().join("missing.key"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("missing.key"), "{msg}");
    }

    #[test]
    fn generated_keys_differ_and_ids_are_short() {
        let (a, b) = (LinkKey::generate().unwrap(), LinkKey::generate().unwrap());
        assert_ne!(a, b);
        assert_eq!(a.id().len(), 8);
        assert_ne!(a.id(), b.id());
    }
}
