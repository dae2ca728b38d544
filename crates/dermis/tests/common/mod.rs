//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// The shared real-data folder: `$DERMIS_DATA`, else `../shared/data` beside the repo root.
/// Tests that need it fail (not skip) when it is missing: CI always has it.
pub fn data_dir() -> PathBuf {
    let dir = match std::env::var_os("DERMIS_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
    };
    assert!(dir.is_dir(), "shared data folder {} not found (set DERMIS_DATA)", dir.display());
    dir
}

/// A file under the shared data folder, e.g. `data_file("mocap/bvh/131_01.bvh")`.
pub fn data_file(relative: &str) -> PathBuf {
    let path = data_dir().join(relative);
    assert!(path.is_file(), "{} not found", path.display());
    path
}

/// A GLB's JSON and binary chunk (the file is trusted: tests build it or read the data).
pub fn glb_parts(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let json = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    let at = 20 + json_len;
    let bin_len = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
    (json, bytes[at + 8..at + 8 + bin_len].to_vec())
}

/// A GLB of `json` and `bin` (chunks padded to 4 bytes).
pub fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend(b"glTF");
    out.extend(2u32.to_le_bytes());
    out.extend((total as u32).to_le_bytes());
    out.extend((j.len() as u32).to_le_bytes());
    out.extend(b"JSON");
    out.extend(&j);
    out.extend((bin.len() as u32).to_le_bytes());
    out.extend(b"BIN\0");
    out.extend(bin);
    out
}

/// The MakeHuman base mesh with its skeleton and painted weights, from the shared data.
pub fn makehuman() -> dermis::character::Character {
    dermis::character::load_makehuman(
        data_file("characters/makehuman/base.obj"),
        data_file("characters/makehuman/default.mhskel"),
        data_file("characters/makehuman/default_weights.mhw"),
    )
    .unwrap()
}
