//! Finding a MakeHuman rig's three files: the base mesh (`.obj`), the skeleton (`.mhskel`)
//! and the weights (`.mhw`), from any one of the first two.

use std::path::{Path, PathBuf};

use super::{has_extension, require_file, CharacterFormat, CharacterOptions, LoadedCharacter};
use crate::character::load_makehuman;
use crate::character::makehuman::mhskel_weights_file;
use crate::error::{Error, Result};

/// The skeleton to bind the OBJ `obj` to: the options', else the only `*.mhskel` beside it.
/// `None`: a bare mesh (asked for, or no skeleton beside it).
pub(super) fn skeleton_for_obj(obj: &Path, options: &CharacterOptions) -> Result<Option<PathBuf>> {
    if let Some(skeleton) = &options.skeleton {
        require_file(skeleton, "MakeHuman skeleton (.mhskel)")?;
        return Ok(Some(skeleton.clone()));
    }
    if options.mesh_only {
        return Ok(None);
    }
    let found = beside(obj, "mhskel")?;
    match found.as_slice() {
        [] if options.weights.is_some() => Err(Error::invalid(
            obj.display().to_string(),
            "weights were given but there is no .mhskel beside the mesh: give the skeleton too",
        )),
        [] => Ok(None),
        [one] => Ok(Some(one.clone())),
        many => Err(Error::invalid(
            obj.display().to_string(),
            format!("{} MakeHuman skeletons beside it ({}): choose one with the skeleton option", many.len(), names(many)),
        )),
    }
}

/// A rig from its `.mhskel`: the mesh is `base.obj` beside it, else the only `.obj` there.
pub(super) fn from_skeleton(mhskel: &Path, options: &CharacterOptions) -> Result<LoadedCharacter> {
    if options.skeleton.is_some() {
        return Err(Error::invalid(
            mhskel.display().to_string(),
            "the skeleton option is for an .obj path; this path is the skeleton already",
        ));
    }
    let base = folder(mhskel).join("base.obj");
    let obj = if base.is_file() {
        base
    } else {
        match beside(mhskel, "obj")?.as_slice() {
            [one] => one.clone(),
            [] => {
                return Err(Error::io(
                    &base,
                    std::io::Error::new(std::io::ErrorKind::NotFound, format!("no MakeHuman base mesh beside {} (base.obj, or one .obj)", mhskel.display())),
                ))
            }
            many => {
                return Err(Error::invalid(
                    mhskel.display().to_string(),
                    format!("no base.obj beside it and {} other meshes ({}): load the .obj with this skeleton instead", many.len(), names(many)),
                ))
            }
        }
    };
    load(&obj, mhskel, options)
}

/// Loads the rig of `obj` and `mhskel`, finding the weights unless the options name them.
pub(super) fn load(obj: &Path, mhskel: &Path, options: &CharacterOptions) -> Result<LoadedCharacter> {
    let weights = match &options.weights {
        Some(w) => {
            require_file(w, "MakeHuman weights (.mhw)")?;
            w.clone()
        }
        None => weights_for(mhskel)?,
    };
    let character = load_makehuman(obj, mhskel, &weights)?;
    Ok(LoadedCharacter {
        character,
        animations: vec![],
        format: CharacterFormat::MakeHuman,
        warnings: vec![],
        files: vec![obj.to_path_buf(), mhskel.to_path_buf(), weights],
    })
}

/// The weights of `mhskel`: the file its `weights_file` key names, else the only `*.mhw`
/// beside it.
fn weights_for(mhskel: &Path) -> Result<PathBuf> {
    if let Some(name) = mhskel_weights_file(mhskel)? {
        let path = folder(mhskel).join(&name);
        require_file(&path, &format!("MakeHuman weights ('{name}', the weights_file of {})", mhskel.display()))?;
        return Ok(path);
    }
    match beside(mhskel, "mhw")?.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(Error::io(
            folder(mhskel),
            std::io::Error::new(std::io::ErrorKind::NotFound, format!("no .mhw weights beside {} and it names no weights_file", mhskel.display())),
        )),
        many => Err(Error::invalid(
            mhskel.display().to_string(),
            format!("{} weights files beside it ({}) and no weights_file key: choose one with the weights option", many.len(), names(many)),
        )),
    }
}

/// The folder holding `path` (`.` for a bare file name).
fn folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The files with extension `ext` in `path`'s folder, sorted by name.
fn beside(path: &Path, ext: &str) -> Result<Vec<PathBuf>> {
    let dir = folder(path);
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut found = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let p = entry.path();
        if has_extension(&p, ext) && p.is_file() {
            found.push(p);
        }
    }
    found.sort();
    Ok(found)
}

fn names(paths: &[PathBuf]) -> String {
    paths.iter().map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()).collect::<Vec<_>>().join(", ")
}
