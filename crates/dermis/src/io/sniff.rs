//! What a file holds, judged from its first bytes ([`HEAD_BYTES`] of them).

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// How many bytes of a file are read to recognise it. MakeHuman's `base.obj` opens with a
/// 1.3 kB licence comment; 64 KiB leaves room for far longer headers and costs one read.
pub(super) const HEAD_BYTES: u64 = 64 * 1024;

/// The format a file's bytes show.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Content {
    /// `glTF` magic: binary glTF.
    Glb,
    /// Text whose first non-blank character is `{`: glTF JSON, or a MakeHuman `.mhskel`.
    Json,
    /// First token `HIERARCHY`.
    Bvh,
    /// First keyword an ASF one (`:version`, `:name`, `:units`, `:documentation`, `:root`,
    /// `:bonedata`, `:hierarchy`).
    Asf,
    /// First keyword an AMC one (`:FULLY-SPECIFIED`, `:DEGREES`, `:RADIANS`) or a frame number.
    Amc,
    /// First statement an OBJ one (`v`, `vt`, `vn`, `f`, `o`, `g`, `s`, `mtllib`, `usemtl`, ...).
    Obj,
    /// `Kaydara FBX Binary` magic, or an ASCII FBX: the `; FBX` comment that opens one, or a
    /// first statement `FBXHeaderExtension:` (after `;` comments).
    Fbx,
    /// No bytes at all.
    Empty,
    /// Text made only of comments and blank lines within the head: the extension decides.
    Comments,
    /// Anything else.
    Unknown,
}

impl Content {
    /// The format in words, for messages.
    pub(super) fn describe(self) -> &'static str {
        match self {
            Content::Glb => "a binary glTF (GLB) file",
            Content::Json => "a JSON file",
            Content::Bvh => "a BVH motion",
            Content::Asf => "an Acclaim ASF skeleton",
            Content::Amc => "an Acclaim AMC motion",
            Content::Obj => "an OBJ mesh",
            Content::Fbx => "an FBX file",
            Content::Empty => "an empty file",
            Content::Comments => "a text file of comments",
            Content::Unknown => "an unknown format",
        }
    }
}

/// Reads the first [`HEAD_BYTES`] of `path`.
pub(super) fn read_head(path: &Path) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::new();
    file.take(HEAD_BYTES).read_to_end(&mut head).map_err(|e| Error::io(path, e))?;
    Ok(head)
}

/// Recognises `head`, the first bytes of a file.
pub(super) fn sniff(head: &[u8]) -> Content {
    if head.is_empty() {
        return Content::Empty;
    }
    if head.starts_with(b"glTF") {
        return Content::Glb;
    }
    if head.starts_with(b"Kaydara FBX Binary") {
        return Content::Fbx;
    }
    let text = head.strip_prefix(b"\xEF\xBB\xBF".as_slice()).unwrap_or(head);
    let start = text.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(text.len());
    let text = &text[start..];
    if text.first() == Some(&b'{') {
        return Content::Json;
    }
    if text.starts_with(b"; FBX") || ascii_fbx(text) {
        return Content::Fbx;
    }
    if text.len() >= 9 && text[..9].eq_ignore_ascii_case(b"HIERARCHY") {
        return Content::Bvh;
    }
    // Line formats: the first token of the first line that is not blank or a `#` comment.
    // A line cut off at the end of the head is not judged.
    let complete = match text.iter().rposition(|&b| b == b'\n') {
        Some(end) if head.len() as u64 >= HEAD_BYTES => &text[..end],
        _ => text,
    };
    for line in complete.split(|&b| b == b'\n') {
        let token = line.split(|b| b.is_ascii_whitespace()).find(|t| !t.is_empty());
        let Some(token) = token else { continue };
        if token.starts_with(b"#") {
            continue;
        }
        let lower = token.to_ascii_lowercase();
        return match lower.as_slice() {
            b":version" | b":name" | b":units" | b":documentation" | b":root" | b":bonedata" | b":hierarchy" => Content::Asf,
            b":fully-specified" | b":degrees" | b":radians" => Content::Amc,
            b"v" | b"vt" | b"vn" | b"vp" | b"f" | b"l" | b"p" | b"o" | b"g" | b"s" | b"mtllib" | b"usemtl" => Content::Obj,
            t if t.iter().all(u8::is_ascii_digit) => Content::Amc,
            _ => Content::Unknown,
        };
    }
    if std::str::from_utf8(complete).is_ok() {
        Content::Comments
    } else {
        Content::Unknown
    }
}

/// Whether `text`'s first statement after `;` comment lines is `FBXHeaderExtension:` (an ASCII
/// FBX whose exporter wrote no `; FBX` banner).
fn ascii_fbx(text: &[u8]) -> bool {
    let mut rest = text;
    loop {
        let start = rest.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(rest.len());
        rest = &rest[start..];
        if rest.first() != Some(&b';') {
            return rest.starts_with(b"FBXHeaderExtension:");
        }
        match rest.iter().position(|&b| b == b'\n') {
            Some(end) => rest = &rest[end..],
            None => return false,
        }
    }
}

/// The first bytes of `head`, escaped and quoted for a message: `"\x00\x01garbage"…`.
pub(super) fn show_bytes(head: &[u8]) -> String {
    const SHOWN: usize = 24;
    let shown: String = head.iter().take(SHOWN).flat_map(|&b| std::ascii::escape_default(b)).map(char::from).collect();
    let more = if head.len() > SHOWN { "…" } else { "" };
    format!("\"{shown}\"{more}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recognises_each_format_by_its_first_bytes() {
        assert_eq!(sniff(b"glTF\x02\x00\x00\x00"), Content::Glb);
        assert_eq!(sniff(b"\xEF\xBB\xBF  {\"asset\": {}}"), Content::Json);
        assert_eq!(sniff(b"HIERARCHY\nROOT Hips"), Content::Bvh);
        assert_eq!(sniff(b"# comment\n:version 1.10\n"), Content::Asf);
        assert_eq!(sniff(b"#!OML:ASF x\n:FULLY-SPECIFIED\n:DEGREES\n1\n"), Content::Amc);
        assert_eq!(sniff(b"1\nroot 0 0 0 0 0 0\n"), Content::Amc);
        assert_eq!(sniff(b"# made by hand\n\nv 0 0 0\n"), Content::Obj);
        assert_eq!(sniff(b"Kaydara FBX Binary  \x00"), Content::Fbx);
        assert_eq!(sniff(b"; FBX 7.4.0 project file\n; ----\nFBXHeaderExtension:  {\n"), Content::Fbx);
        assert_eq!(sniff(b"; exported by a tool\n\n; more\nFBXHeaderExtension:  {\n"), Content::Fbx);
        assert_eq!(sniff(b"FBXHeaderExtension:  {\n\tFBXHeaderVersion: 1003\n"), Content::Fbx);
        assert_eq!(sniff(b"; a comment\nsomething else\n"), Content::Unknown);
        assert_eq!(sniff(b""), Content::Empty);
        assert_eq!(sniff(b"# only a comment\n"), Content::Comments);
        assert_eq!(sniff(b"\x00\x01\x02garbage"), Content::Unknown);
        assert_eq!(sniff(b"hello world\n"), Content::Unknown);
    }

    #[test]
    fn shows_bytes_escaped_and_truncated() {
        assert_eq!(show_bytes(b"\x00ab\n"), "\"\\x00ab\\n\"");
        assert!(show_bytes(&[b'x'; 100]).ends_with("\"…"));
    }
}
