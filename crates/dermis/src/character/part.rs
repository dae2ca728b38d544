//! What a character is made of: its parts (the meshes of its file, each with a material) and
//! the materials, textures and images they show.
//!
//! A character's mesh is every part concatenated: part `p` owns the vertices
//! `parts[p].vertices` and the faces `parts[p].faces`, and its faces index only its own
//! vertices. Readers build the parts from the file (a glTF primitive, an FBX mesh material);
//! characters built in code have one part covering the whole mesh.

use std::ops::Range;

use glam::Vec3;

use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// How a part follows the skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PartKind {
    /// Skinned by per-vertex weights over several joints.
    Skinned,
    /// Moves rigidly with one joint (a glTF mesh parented to a joint node without a skin): its
    /// vertices carry weight 1 on `joint`.
    Rigid {
        /// The joint (skeleton index) the part follows.
        joint: usize,
    },
    /// Does not move with the skeleton (an unskinned mesh outside the joint hierarchy): posing
    /// leaves its vertices where they are.
    Static,
}

impl PartKind {
    /// `"skinned"`, `"rigid"` or `"static"`.
    pub fn label(&self) -> &'static str {
        match self {
            PartKind::Skinned => "skinned",
            PartKind::Rigid { .. } => "rigid",
            PartKind::Static => "static",
        }
    }
}

/// A morph target (blend shape) of one part: offsets of its vertices, in the character's
/// bind-pose frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MorphTarget {
    /// The target's name (glTF `extras.targetNames`), or `target<i>`.
    pub name: String,
    /// Position offsets `[part vertices]`.
    pub positions: Vec<Vec3>,
    /// Normal offsets `[part vertices]`, where the file has them.
    pub normals: Option<Vec<Vec3>>,
    /// The weight the file gives the target at rest (glTF `mesh.weights`), 0 if none.
    pub default_weight: f32,
}

/// One piece of a character: a contiguous run of its vertices and faces with one material.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// The mesh node's name, `:<primitive>` appended when the node has several.
    pub name: String,
    /// Skinned, rigid or static.
    pub kind: PartKind,
    /// Index into [`Shading::materials`], or `None` for the viewer's default.
    pub material: Option<usize>,
    /// The part's vertices in the character's mesh.
    pub vertices: Range<usize>,
    /// The part's faces in the character's mesh; they index only `vertices`.
    pub faces: Range<usize>,
    /// The part's morph targets (may be empty).
    pub morph_targets: Vec<MorphTarget>,
}

impl Part {
    /// One skinned part named `name` covering all of `mesh`.
    pub fn whole(name: &str, mesh: &Mesh) -> Part {
        Part {
            name: name.to_string(),
            kind: PartKind::Skinned,
            material: None,
            vertices: 0..mesh.positions.len(),
            faces: 0..mesh.faces.len(),
            morph_targets: vec![],
        }
    }
}

/// How a material's alpha is used (glTF `alphaMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AlphaMode {
    /// Alpha ignored.
    #[default]
    Opaque,
    /// Cut out below [`Material::alpha_cutoff`].
    Mask,
    /// Blended.
    Blend,
}

/// A texture used by a material, with the UV set it reads and its strength (normal-map scale,
/// occlusion strength; 1 for the others).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TextureSlot {
    /// Index into [`Shading::textures`].
    pub texture: usize,
    /// The UV set (0 = the mesh's `uvs`).
    pub tex_coord: u32,
    /// Normal scale or occlusion strength; 1 elsewhere.
    pub strength: f32,
}

/// A metallic-roughness material, as glTF 2.0 core defines it (extensions other than
/// `KHR_materials_unlit` are not kept).
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// The material's name.
    pub name: String,
    /// Linear RGBA base colour factor.
    pub base_color: [f32; 4],
    /// Metalness factor, 0..=1.
    pub metallic: f32,
    /// Roughness factor, 0..=1.
    pub roughness: f32,
    /// Linear RGB emissive factor.
    pub emissive: [f32; 3],
    /// How alpha is used.
    pub alpha_mode: AlphaMode,
    /// The cutoff for [`AlphaMode::Mask`].
    pub alpha_cutoff: f32,
    /// Whether back faces are drawn.
    pub double_sided: bool,
    /// `KHR_materials_unlit`: shaded by its base colour alone.
    pub unlit: bool,
    /// Base colour texture.
    pub base_color_texture: Option<TextureSlot>,
    /// Metallic (B) and roughness (G) texture.
    pub metallic_roughness_texture: Option<TextureSlot>,
    /// Tangent-space normal map.
    pub normal_texture: Option<TextureSlot>,
    /// Ambient occlusion (R).
    pub occlusion_texture: Option<TextureSlot>,
    /// Emission colour texture.
    pub emissive_texture: Option<TextureSlot>,
}

impl Default for Material {
    /// glTF's defaults: white, fully metallic and rough, opaque, single-sided.
    fn default() -> Self {
        Material {
            name: String::new(),
            base_color: [1.0; 4],
            metallic: 1.0,
            roughness: 1.0,
            emissive: [0.0; 3],
            alpha_mode: AlphaMode::Opaque,
            alpha_cutoff: 0.5,
            double_sided: false,
            unlit: false,
            base_color_texture: None,
            metallic_roughness_texture: None,
            normal_texture: None,
            occlusion_texture: None,
            emissive_texture: None,
        }
    }
}

impl Material {
    /// The texture slots that are set, with their glTF names.
    pub fn texture_slots(&self) -> impl Iterator<Item = (&'static str, &TextureSlot)> {
        [
            ("baseColorTexture", &self.base_color_texture),
            ("metallicRoughnessTexture", &self.metallic_roughness_texture),
            ("normalTexture", &self.normal_texture),
            ("occlusionTexture", &self.occlusion_texture),
            ("emissiveTexture", &self.emissive_texture),
        ]
        .into_iter()
        .filter_map(|(name, slot)| slot.as_ref().map(|s| (name, s)))
    }
}

/// Texture filtering and wrapping (glTF sampler; OpenGL enum values).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sampler {
    /// Magnification filter (9728 NEAREST, 9729 LINEAR), `None` for the viewer's choice.
    pub mag_filter: Option<u32>,
    /// Minification filter, `None` for the viewer's choice.
    pub min_filter: Option<u32>,
    /// S wrapping (10497 REPEAT, 33071 CLAMP_TO_EDGE, 33648 MIRRORED_REPEAT).
    pub wrap_s: u32,
    /// T wrapping.
    pub wrap_t: u32,
}

impl Default for Sampler {
    fn default() -> Self {
        Sampler {
            mag_filter: None,
            min_filter: None,
            wrap_s: 10497,
            wrap_t: 10497,
        }
    }
}

/// An image with its sampler.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// The texture's name.
    pub name: String,
    /// Index into [`Shading::images`].
    pub image: usize,
    /// How it is filtered and wrapped.
    pub sampler: Sampler,
}

/// An encoded image (PNG, JPEG, …), kept byte for byte.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// The image's name (glTF `name`, or its file name).
    pub name: String,
    /// `image/png`, `image/jpeg`, …
    pub mime_type: String,
    /// The encoded file.
    pub bytes: Vec<u8>,
}

impl Image {
    /// The MIME type an encoded image's first bytes show: PNG, JPEG or WebP, else `None`.
    pub fn sniff_mime_type(bytes: &[u8]) -> Option<&'static str> {
        if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some("image/png")
        } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
            Some("image/jpeg")
        } else if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
            Some("image/webp")
        } else {
            None
        }
    }
}

/// The materials, textures and images a character's parts refer to.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Shading {
    /// Materials, referred to by [`Part::material`].
    pub materials: Vec<Material>,
    /// Textures, referred to by materials' [`TextureSlot`]s.
    pub textures: Vec<Texture>,
    /// Images, referred to by [`Texture::image`].
    pub images: Vec<Image>,
}

impl Shading {
    /// Checks that every index points at an element: textures at images, materials' slots
    /// at textures.
    pub fn validate(&self) -> Result<()> {
        for (t, tex) in self.textures.iter().enumerate() {
            if tex.image >= self.images.len() {
                return Err(Error::invalid(
                    format!("shading.textures[{t}].image"),
                    format!("{} is past the {} images", tex.image, self.images.len()),
                ));
            }
        }
        for (m, mat) in self.materials.iter().enumerate() {
            for (slot, s) in mat.texture_slots() {
                if s.texture >= self.textures.len() {
                    return Err(Error::invalid(
                        format!("shading.materials[{m}].{slot}"),
                        format!(
                            "texture {} is past the {} textures",
                            s.texture,
                            self.textures.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Checks `parts` against a mesh of `num_vertices` vertices, `faces` and `num_materials`
/// materials: the parts tile the vertices and the faces in order, each face indexes its own
/// part's vertices, rigid joints exist, morph targets have one offset per part vertex.
pub fn validate_parts(
    parts: &[Part],
    faces: &[[u32; 3]],
    num_vertices: usize,
    num_joints: usize,
    num_materials: usize,
) -> Result<()> {
    let (mut v_end, mut f_end) = (0, 0);
    for (p, part) in parts.iter().enumerate() {
        let what = |field: &str| format!("parts[{p}] ('{}').{field}", part.name);
        if part.vertices.start != v_end || part.vertices.end < part.vertices.start {
            return Err(Error::invalid(
                what("vertices"),
                format!(
                    "{:?} does not continue the previous part (vertex {v_end})",
                    part.vertices
                ),
            ));
        }
        if part.faces.start != f_end || part.faces.end < part.faces.start {
            return Err(Error::invalid(
                what("faces"),
                format!(
                    "{:?} does not continue the previous part (face {f_end})",
                    part.faces
                ),
            ));
        }
        (v_end, f_end) = (part.vertices.end, part.faces.end);
        if v_end > num_vertices || f_end > faces.len() {
            return Err(Error::invalid(
                what("vertices"),
                format!(
                    "runs past the mesh ({num_vertices} vertices, {} faces)",
                    faces.len()
                ),
            ));
        }
        if let Some(f) = faces[part.faces.clone()]
            .iter()
            .position(|f| f.iter().any(|&i| !part.vertices.contains(&(i as usize))))
        {
            return Err(Error::invalid(
                what("faces"),
                format!(
                    "face {} uses a vertex outside the part's {:?}",
                    part.faces.start + f,
                    part.vertices
                ),
            ));
        }
        if let PartKind::Rigid { joint } = part.kind {
            if joint >= num_joints {
                return Err(Error::invalid(
                    what("kind"),
                    format!("rigid on joint {joint}, past the {num_joints} joints"),
                ));
            }
        }
        if let Some(m) = part.material.filter(|&m| m >= num_materials) {
            return Err(Error::invalid(
                what("material"),
                format!("{m} is past the {num_materials} materials"),
            ));
        }
        let n = part.vertices.len();
        for (t, target) in part.morph_targets.iter().enumerate() {
            if target.positions.len() != n || target.normals.as_ref().is_some_and(|v| v.len() != n)
            {
                return Err(Error::invalid(
                    what(&format!("morph_targets[{t}]")),
                    format!("needs one offset per part vertex ({n})"),
                ));
            }
        }
    }
    if v_end != num_vertices || f_end != faces.len() {
        return Err(Error::invalid(
            "parts",
            format!(
                "cover {v_end} of {num_vertices} vertices and {f_end} of {} faces",
                faces.len()
            ),
        ));
    }
    Ok(())
}
