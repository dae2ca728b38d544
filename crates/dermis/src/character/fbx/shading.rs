//! FBX materials as glTF metallic-roughness materials, their textures and images.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

use crate::character::{AlphaMode, Image, Material, Sampler, Shading, Texture, TextureSlot};

/// The most bytes one texture file may have (a 16k RGBA PNG is well under this).
const MAX_IMAGE_BYTES: u64 = 512 << 20;

/// Every material of the scene, in `typed_id` order (parts refer to them by that index).
pub(super) fn read(scene: &ufbx::Scene, folder: Option<&Path>, warnings: &mut Vec<String>) -> Shading {
    let mut shading = Shading::default();
    let mut texture_of: HashMap<u32, Option<usize>> = HashMap::new();
    for m in scene.materials.iter() {
        let pbr = &m.pbr;
        let value = |map: &ufbx::MaterialMap, default: f64| if map.has_value && map.value_vec4.x.is_finite() { map.value_vec4.x } else { default };
        let colour = |map: &ufbx::MaterialMap| map.has_value.then_some([map.value_vec4.x, map.value_vec4.y, map.value_vec4.z]).filter(|c| c.iter().all(|v| v.is_finite()));
        let base = colour(&pbr.base_color).or_else(|| colour(&m.fbx.diffuse_color)).unwrap_or([1.0; 3]);
        let factor = value(&pbr.base_factor, 1.0);
        let alpha = value(&pbr.opacity, 1.0).clamp(0.0, 1.0) as f32;
        let emission = colour(&pbr.emission_color).unwrap_or([0.0; 3]);
        let emission_factor = value(&pbr.emission_factor, 1.0);
        let unit = |v: f64| (v.clamp(0.0, 1.0)) as f32;
        let mut slot = |map: &ufbx::MaterialMap, shading: &mut Shading| -> Option<TextureSlot> {
            let tex = map.texture.as_ref()?;
            let t = *texture_of.entry(tex.element.typed_id).or_insert_with(|| texture(tex, folder, shading, warnings));
            t.map(|texture| TextureSlot { texture, tex_coord: 0, strength: 1.0 })
        };
        let material = Material {
            name: m.element.name.to_string(),
            base_color: [unit(base[0] * factor), unit(base[1] * factor), unit(base[2] * factor), alpha],
            metallic: unit(value(&pbr.metalness, 0.0)),
            roughness: unit(value(&pbr.roughness, 1.0)),
            emissive: emission.map(|c| unit(c * emission_factor)),
            alpha_mode: if alpha < 1.0 { AlphaMode::Blend } else { AlphaMode::Opaque },
            base_color_texture: slot(&pbr.base_color, &mut shading),
            normal_texture: slot(&pbr.normal_map, &mut shading),
            occlusion_texture: slot(&pbr.ambient_occlusion, &mut shading),
            emissive_texture: slot(&pbr.emission_color, &mut shading),
            ..Material::default()
        };
        shading.materials.push(material);
    }
    shading
}

/// The texture (and its image) for `tex`, or `None` (with a warning) when no image can be had.
fn texture(tex: &ufbx::Texture, folder: Option<&Path>, shading: &mut Shading, warnings: &mut Vec<String>) -> Option<usize> {
    // A layered texture shows its first file texture.
    let file_tex: &ufbx::Texture = if tex.type_ == ufbx::TextureType::File { tex } else { tex.file_textures.first()? };
    let name = file_tex.element.name.to_string();
    let bytes = if !file_tex.content.is_empty() {
        file_tex.content.to_vec()
    } else if let Some(video) = file_tex.video.as_ref().filter(|v| !v.content.is_empty()) {
        video.content.to_vec()
    } else {
        match file_bytes(file_tex, folder) {
            Ok(bytes) => bytes,
            Err(why) => {
                warnings.push(format!("texture '{name}': {why}; the material keeps its colour"));
                return None;
            }
        }
    };
    let file_name = Path::new(&file_tex.relative_filename.replace('\\', "/")).file_name().map(|s| s.to_string_lossy().into_owned());
    let mime_type = mime(&bytes, file_name.as_deref().unwrap_or(""));
    shading.images.push(Image { name: file_name.unwrap_or_else(|| name.clone()), mime_type, bytes });
    let wrap = |w: ufbx::WrapMode| if w == ufbx::WrapMode::Clamp { 33071 } else { 10497 };
    shading.textures.push(Texture { name, image: shading.images.len() - 1, sampler: Sampler { wrap_s: wrap(file_tex.wrap_u), wrap_t: wrap(file_tex.wrap_v), ..Sampler::default() } });
    Some(shading.textures.len() - 1)
}

/// A texture's file inside `folder`: its relative path, else its file name there. Paths that
/// leave the folder are refused.
fn file_bytes(tex: &ufbx::Texture, folder: Option<&Path>) -> Result<Vec<u8>, String> {
    let relative = tex.relative_filename.replace('\\', "/");
    let absolute = tex.filename.replace('\\', "/");
    if relative.is_empty() && absolute.is_empty() {
        return Err("no embedded image and no file name".into());
    }
    let folder = folder.ok_or("the image is a file and the FBX was read from memory")?;
    let mut candidates: Vec<PathBuf> = Vec::new();
    if !relative.is_empty() {
        let rel = Path::new(&relative);
        let escapes = relative.starts_with('/') || relative.contains(':') || rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir));
        if escapes {
            return Err(format!("its path '{relative}' leaves the FBX file's folder (absolute paths and '..' are refused)"));
        }
        candidates.push(folder.join(rel));
    }
    for name in [&relative, &absolute] {
        if let Some(base) = Path::new(name.as_str()).file_name() {
            candidates.push(folder.join(base));
        }
    }
    for path in &candidates {
        if let Ok(meta) = std::fs::metadata(path) {
            if meta.is_file() && meta.len() <= MAX_IMAGE_BYTES {
                return std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()));
            }
        }
    }
    let shown = if relative.is_empty() { absolute } else { relative };
    Err(format!("'{shown}' is not in {}", folder.display()))
}

/// The MIME type of an encoded image, by its magic bytes, else by its extension.
fn mime(bytes: &[u8], file_name: &str) -> String {
    let ext = file_name.rsplit('.').next().unwrap_or("").to_ascii_lowercase();
    let by_ext = match ext.as_str() {
        "png" => "image/png",
        "jpg" | "jpeg" => "image/jpeg",
        "tga" => "image/x-tga",
        "bmp" => "image/bmp",
        "tif" | "tiff" => "image/tiff",
        "dds" => "image/vnd-ms.dds",
        "webp" => "image/webp",
        _ => "application/octet-stream",
    };
    Image::sniff_mime_type(bytes).unwrap_or(by_ext).to_string()
}
