//! Joint-name maps: built-in rig presets, automatic choice, and user JSON files.
//!
//! A preset names the joints of one rig family by *role* (`hips`, `upleg.L`, `forearm.R`, …).
//! Two presets give a joint map by role: character joint ← motion joint for every role both
//! rigs name. [`auto_joint_map`] scores every preset against each skeleton (the share of the
//! preset's names the skeleton has) and pairs the best two.
//!
//! Names match exactly, or after dropping a namespace prefix (`mixamorig:Hips` matches `Hips`).
//!
//! | preset | rig |
//! |---|---|
//! | `cmu-asf` | CMU Acclaim ASF bones (`root`, `lfemur`, `lradius`, …; also dermis' procedural character) |
//! | `cmu-bvh` | CMU BVH conversions by cgspeed (`Hips`, `LeftHip`, `LeftElbow`, …) |
//! | `makehuman` | MakeHuman `default.mhskel` (163 bones: `upperleg01.L`, `lowerarm01.L`, …) |
//! | `makehuman-soft1` | MakeHuman's older `soft1` BVH rig (`UpLeg_L`, `LoArm_L`, …) |
//! | `cesiumman` | Khronos CesiumMan (`leg_joint_L_1`, `Skeleton_arm_joint_L__4_`, …) |
//! | `mixamo` | Adobe Mixamo (`mixamorig:Hips`, `mixamorig:LeftUpLeg`, …) |
//! | `rigify` | Blender Rigify deform bones (`DEF-spine`, `DEF-thigh.L`, …) |

use std::collections::HashSet;
use std::path::Path;

use crate::character::Character;
use crate::error::{Error, Result};
use crate::skeleton::Skeleton;

/// Roles of the centre line, root first.
pub const CENTRE_ROLES: &[&str] = &["hips", "spine_lower", "spine_upper", "chest", "neck_lower", "neck_upper", "head"];
/// Roles of each side (suffixed `.L` / `.R`).
pub const SIDE_ROLES: &[&str] = &["hip", "upleg", "leg", "foot", "toe", "clavicle", "arm", "forearm", "wrist", "hand", "fingers", "thumb"];

/// A rig family's joint names by role.
///
/// Side names are patterns: `{s}` → `l`/`r`, `{S}` → `L`/`R`, `{Side}` → `Left`/`Right`, or
/// `left|right` spelled out where a rig is not symmetric in its naming.
pub struct Preset {
    /// Short name, e.g. `"cmu-asf"`.
    pub name: &'static str,
    /// `(role, joint)` on the centre line.
    pub centre: &'static [(&'static str, &'static str)],
    /// `(role, pattern)` for each side.
    pub sides: &'static [(&'static str, &'static str)],
}

/// The built-in presets.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "cmu-asf",
        centre: &[("hips", "root"), ("spine_lower", "lowerback"), ("spine_upper", "upperback"), ("chest", "thorax"), ("neck_lower", "lowerneck"), ("neck_upper", "upperneck"), ("head", "head")],
        sides: &[
            ("hip", "{s}hipjoint"), ("upleg", "{s}femur"), ("leg", "{s}tibia"), ("foot", "{s}foot"), ("toe", "{s}toes"),
            ("clavicle", "{s}clavicle"), ("arm", "{s}humerus"), ("forearm", "{s}radius"), ("wrist", "{s}wrist"), ("hand", "{s}hand"), ("fingers", "{s}fingers"), ("thumb", "{s}thumb"),
        ],
    },
    Preset {
        name: "cmu-bvh",
        centre: &[("hips", "Hips"), ("spine_lower", "lowerback"), ("spine_upper", "Chest"), ("chest", "Chest2"), ("neck_lower", "lowerneck"), ("neck_upper", "Neck"), ("head", "Head")],
        sides: &[
            ("hip", "{S}HipJoint"), ("upleg", "{Side}Hip"), ("leg", "{Side}Knee"), ("foot", "{Side}Ankle"), ("toe", "{Side}Toe"),
            ("clavicle", "{Side}Collar"), ("arm", "{Side}Shoulder"), ("forearm", "{Side}Elbow"), ("wrist", "{Side}Wrist"), ("hand", "{s}hand"), ("fingers", "{S}Fingers"), ("thumb", "{S}Thumb"),
        ],
    },
    Preset {
        name: "makehuman",
        centre: &[("hips", "root"), ("spine_lower", "spine05"), ("spine_upper", "spine03"), ("chest", "spine01"), ("neck_lower", "neck01"), ("neck_upper", "neck02"), ("head", "head")],
        sides: &[
            ("hip", "pelvis.{S}"), ("upleg", "upperleg01.{S}"), ("leg", "lowerleg01.{S}"), ("foot", "foot.{S}"), ("toe", "toe3-1.{S}"),
            ("clavicle", "clavicle.{S}"), ("arm", "upperarm01.{S}"), ("forearm", "lowerarm01.{S}"), ("wrist", "wrist.{S}"), ("hand", "finger3-1.{S}"), ("fingers", "finger3-2.{S}"), ("thumb", "finger1-1.{S}"),
        ],
    },
    Preset {
        name: "makehuman-soft1",
        centre: &[("hips", "Root"), ("spine_lower", "Spine1"), ("spine_upper", "Spine2"), ("chest", "Spine3"), ("neck_lower", "Neck"), ("head", "Head")],
        sides: &[
            ("upleg", "UpLeg_{S}"), ("leg", "LoLeg_{S}"), ("foot", "Foot_{S}"), ("toe", "Toe_{S}"),
            ("clavicle", "Clavicle_{S}"), ("arm", "UpArm_{S}"), ("forearm", "LoArm_{S}"), ("wrist", "Hand_{S}"), ("hand", "Middle1_{S}"), ("fingers", "Middle2_{S}"), ("thumb", "Thumb1_{S}"),
        ],
    },
    Preset {
        name: "cesiumman",
        centre: &[("hips", "Skeleton_torso_joint_1"), ("spine_lower", "Skeleton_torso_joint_2"), ("chest", "torso_joint_3"), ("neck_lower", "Skeleton_neck_joint_1"), ("head", "Skeleton_neck_joint_2")],
        sides: &[
            ("upleg", "leg_joint_{S}_1"), ("leg", "leg_joint_{S}_2"), ("foot", "leg_joint_{S}_3"), ("toe", "leg_joint_{S}_5"),
            ("arm", "Skeleton_arm_joint_L__4_|Skeleton_arm_joint_R"), ("forearm", "Skeleton_arm_joint_L__3_|Skeleton_arm_joint_R__2_"), ("wrist", "Skeleton_arm_joint_L__2_|Skeleton_arm_joint_R__3_"),
        ],
    },
    Preset {
        name: "mixamo",
        centre: &[("hips", "Hips"), ("spine_lower", "Spine"), ("spine_upper", "Spine1"), ("chest", "Spine2"), ("neck_lower", "Neck"), ("head", "Head")],
        sides: &[
            ("upleg", "{Side}UpLeg"), ("leg", "{Side}Leg"), ("foot", "{Side}Foot"), ("toe", "{Side}ToeBase"),
            ("clavicle", "{Side}Shoulder"), ("arm", "{Side}Arm"), ("forearm", "{Side}ForeArm"), ("wrist", "{Side}Hand"), ("hand", "{Side}HandMiddle1"), ("fingers", "{Side}HandMiddle2"), ("thumb", "{Side}HandThumb1"),
        ],
    },
    Preset {
        name: "rigify",
        centre: &[("hips", "DEF-spine"), ("spine_lower", "DEF-spine.001"), ("spine_upper", "DEF-spine.002"), ("chest", "DEF-spine.003"), ("neck_lower", "DEF-spine.004"), ("neck_upper", "DEF-spine.005"), ("head", "DEF-spine.006")],
        sides: &[
            ("hip", "DEF-pelvis.{S}"), ("upleg", "DEF-thigh.{S}"), ("leg", "DEF-shin.{S}"), ("foot", "DEF-foot.{S}"), ("toe", "DEF-toe.{S}"),
            ("clavicle", "DEF-shoulder.{S}"), ("arm", "DEF-upper_arm.{S}"), ("forearm", "DEF-forearm.{S}"), ("wrist", "DEF-hand.{S}"), ("hand", "DEF-f_middle.01.{S}"), ("fingers", "DEF-f_middle.02.{S}"), ("thumb", "DEF-thumb.01.{S}"),
        ],
    },
];

impl Preset {
    /// `(role, joint name)` for every role, sides expanded (`upleg.L`, `upleg.R`, …).
    pub fn roles(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = self.centre.iter().map(|&(r, n)| (r.to_string(), n.to_string())).collect();
        for (side, (s, big_s, word)) in [("L", ("l", "L", "Left")), ("R", ("r", "R", "Right"))] {
            for &(role, pattern) in self.sides {
                let name = match pattern.split_once('|') {
                    Some((left, right)) => if side == "L" { left } else { right }.to_string(),
                    None => pattern.replace("{Side}", word).replace("{s}", s).replace("{S}", big_s),
                };
                out.push((format!("{role}.{side}"), name));
            }
        }
        out
    }

    /// Share of this preset's joints that `skeleton` has (0..=1).
    pub fn score(&self, skeleton: &Skeleton) -> f64 {
        let roles = self.roles();
        let found = roles.iter().filter(|(_, n)| find_joint(skeleton, n).is_some()).count();
        found as f64 / roles.len() as f64
    }
}

/// The preset called `name`.
pub fn preset(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// Index of the joint called `name`, exactly or after dropping a `namespace:` prefix.
pub fn find_joint(skeleton: &Skeleton, name: &str) -> Option<usize> {
    skeleton.index_of(name).or_else(|| skeleton.names.iter().position(|n| n.rsplit(':').next() == Some(name)))
}

/// The preset that matches `skeleton` best, with its score; `None` below half the names.
pub fn best_preset(skeleton: &Skeleton) -> Option<(&'static Preset, f64)> {
    let mut best: Option<(&'static Preset, f64)> = None;
    for p in PRESETS {
        let s = p.score(skeleton);
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((p, s));
        }
    }
    best.filter(|&(_, s)| s >= 0.5)
}

/// A joint map: which motion joint drives each character joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointMap {
    /// `(character joint, motion joint)` names.
    pub pairs: Vec<(String, String)>,
    /// Where it came from: `"cmu-asf -> makehuman"`, or `"user"`.
    pub source: String,
}

/// Pairs `character` and `motion` joints by role through the two best-matching presets.
///
/// Errors when either skeleton matches no preset (fewer than half its names), naming the best
/// candidate and its score, so the user knows to pass a map file.
pub fn auto_joint_map(character: &Skeleton, motion: &Skeleton) -> Result<JointMap> {
    let pick = |s: &Skeleton, what: &str| {
        best_preset(s).ok_or_else(|| {
            let (p, score) = PRESETS.iter().map(|p| (p.name, p.score(s))).fold(("none", 0.0), |a, b| if b.1 > a.1 { b } else { a });
            Error::retarget(
                format!("the {what} skeleton matches no built-in rig (best: {p}, {:.0}% of its names); pass a joint map", score * 100.0),
            )
        })
    };
    let (tp, _) = pick(character, "character")?;
    let (sp, _) = pick(motion, "motion")?;
    let source_roles = sp.roles();
    let mut pairs = Vec::new();
    for (role, target_name) in tp.roles() {
        let Some(t) = find_joint(character, &target_name) else { continue };
        let Some((_, source_name)) = source_roles.iter().find(|(r, _)| *r == role) else { continue };
        let Some(s) = find_joint(motion, source_name) else { continue };
        pairs.push((character.names[t].clone(), motion.names[s].clone()));
    }
    Ok(JointMap { pairs, source: format!("{} -> {}", sp.name, tp.name) })
}

/// dermis's role for each VRM humanoid bone (VRM 0.x and 1.0 share the names, except the
/// thumb's first bone: `ThumbProximal` in 0.x, `ThumbMetacarpal` in 1.0).
pub const VRM_ROLES: &[(&str, &str)] = &[
    ("hips", "hips"),
    ("spine", "spine_lower"),
    ("chest", "spine_upper"),
    ("upperChest", "chest"),
    ("neck", "neck_lower"),
    ("head", "head"),
    ("leftUpperLeg", "upleg.L"),
    ("leftLowerLeg", "leg.L"),
    ("leftFoot", "foot.L"),
    ("leftToes", "toe.L"),
    ("leftShoulder", "clavicle.L"),
    ("leftUpperArm", "arm.L"),
    ("leftLowerArm", "forearm.L"),
    ("leftHand", "wrist.L"),
    ("leftMiddleProximal", "hand.L"),
    ("leftMiddleIntermediate", "fingers.L"),
    ("leftThumbMetacarpal", "thumb.L"),
    ("leftThumbProximal", "thumb.L"),
    ("rightUpperLeg", "upleg.R"),
    ("rightLowerLeg", "leg.R"),
    ("rightFoot", "foot.R"),
    ("rightToes", "toe.R"),
    ("rightShoulder", "clavicle.R"),
    ("rightUpperArm", "arm.R"),
    ("rightLowerArm", "forearm.R"),
    ("rightHand", "wrist.R"),
    ("rightMiddleProximal", "hand.R"),
    ("rightMiddleIntermediate", "fingers.R"),
    ("rightThumbMetacarpal", "thumb.R"),
    ("rightThumbProximal", "thumb.R"),
];

/// The joint map for `character` driven by `motion`: through the character's own humanoid
/// map when its file has one (VRM: role → joint, so any naming works), else by name presets
/// ([`auto_joint_map`]). The motion's joints are always found by preset.
pub fn joint_map_for(character: &Character, motion: &Skeleton) -> Result<JointMap> {
    if character.humanoid.is_empty() {
        return auto_joint_map(&character.skeleton, motion);
    }
    let source = best_preset(motion).ok_or_else(|| Error::retarget("the motion skeleton matches no built-in rig; pass a joint map"))?.0;
    let source_roles = source.roles();
    let mut pairs = Vec::new();
    let mut used = HashSet::new();
    for (vrm_role, joint) in &character.humanoid {
        let Some(&(_, role)) = VRM_ROLES.iter().find(|(v, _)| v == vrm_role) else { continue };
        let Some((_, source_name)) = source_roles.iter().find(|(r, _)| r == role) else { continue };
        let Some(s) = find_joint(motion, source_name) else { continue };
        if character.skeleton.index_of(joint).is_some() && used.insert(role) {
            pairs.push((joint.clone(), motion.names[s].clone()));
        }
    }
    Ok(JointMap { pairs, source: format!("{} -> humanoid map of the file", source.name) })
}

/// Parses a user joint map `{"character_joint": "motion_joint", ...}`; `file` names the source
/// in errors. Names are checked against the skeletons by [`super::retarget`].
pub fn parse_joint_map(text: &str, file: &str) -> Result<JointMap> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|e| Error::parse(file, e.line(), e.to_string()))?;
    let object = value.as_object().ok_or_else(|| Error::parse(file, 1, "a joint map is a JSON object {\"character_joint\": \"motion_joint\", ...}"))?;
    let mut pairs = Vec::with_capacity(object.len());
    for (k, v) in object {
        let s = v.as_str().ok_or_else(|| Error::parse(file, 0, format!("joint map entry '{k}': the motion joint must be a string, not {v}")))?;
        pairs.push((k.clone(), s.to_string()));
    }
    Ok(JointMap { pairs, source: "user".to_string() })
}

/// Reads a user joint map file (see [`parse_joint_map`]).
pub fn read_joint_map(path: impl AsRef<Path>) -> Result<JointMap> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_joint_map(&text, &path.display().to_string())
}

/// Checks that every presets' names are unique within it (a typo would map two roles to one
/// joint).
#[allow(dead_code)]
fn presets_are_consistent() -> bool {
    PRESETS.iter().all(|p| {
        let roles = p.roles();
        let names: HashSet<_> = roles.iter().map(|(_, n)| n).collect();
        names.len() == roles.len()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::character::procedural::procedural_skeleton;
    use glam::DMat4;

    fn named(names: &[&str]) -> Skeleton {
        let n = names.len();
        Skeleton::new(names.iter().map(|s| s.to_string()).collect(), (0..n).map(|i| if i == 0 { None } else { Some(0) }).collect(), vec![DMat4::IDENTITY; n]).unwrap()
    }

    #[test]
    fn presets_name_each_joint_once() {
        assert!(presets_are_consistent());
        for p in PRESETS {
            let roles = p.roles();
            assert_eq!(roles.len(), p.centre.len() + 2 * p.sides.len());
            assert!(roles.iter().all(|(_, n)| !n.contains('{')), "{}", p.name);
        }
    }

    #[test]
    fn procedural_skeleton_is_cmu_asf() {
        let (p, score) = best_preset(&procedural_skeleton()).unwrap();
        assert_eq!((p.name, score), ("cmu-asf", 1.0));
    }

    #[test]
    fn mixamo_namespace_and_auto_pairs() {
        let mixamo = named(&["mixamorig:Hips", "mixamorig:Spine", "mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:RightUpLeg", "mixamorig:RightLeg", "mixamorig:Head", "mixamorig:LeftArm", "mixamorig:RightArm", "mixamorig:LeftForeArm", "mixamorig:RightForeArm", "mixamorig:LeftFoot", "mixamorig:RightFoot", "mixamorig:Neck", "mixamorig:Spine1", "mixamorig:Spine2", "mixamorig:LeftHand", "mixamorig:RightHand", "mixamorig:LeftShoulder", "mixamorig:RightShoulder"]);
        let (p, _) = best_preset(&mixamo).unwrap();
        assert_eq!(p.name, "mixamo");
        let map = auto_joint_map(&mixamo, &procedural_skeleton()).unwrap();
        assert_eq!(map.source, "cmu-asf -> mixamo");
        assert!(map.pairs.contains(&("mixamorig:LeftForeArm".to_string(), "lradius".to_string())));
        assert!(map.pairs.contains(&("mixamorig:Hips".to_string(), "root".to_string())));
        assert!(map.pairs.contains(&("mixamorig:RightUpLeg".to_string(), "rfemur".to_string())));
    }

    #[test]
    fn rigify_deform_bones_pick_the_rigify_preset() {
        let p = preset("rigify").unwrap();
        let names: Vec<String> = p.roles().into_iter().map(|(_, n)| n).collect();
        let mut rig: Vec<&str> = names.iter().map(String::as_str).collect();
        rig.retain(|n| !n.contains("thumb")); // a partial rig still matches
        rig.insert(0, "root");
        let (best, score) = best_preset(&named(&rig)).unwrap();
        assert_eq!(best.name, "rigify");
        assert!(score > 0.9 && score < 1.0, "{score}");
        let map = auto_joint_map(&named(&rig), &procedural_skeleton()).unwrap();
        assert_eq!(map.source, "cmu-asf -> rigify");
        assert!(map.pairs.contains(&("DEF-shin.L".to_string(), "ltibia".to_string())));
        assert!(map.pairs.contains(&("DEF-upper_arm.R".to_string(), "rhumerus".to_string())));
    }

    #[test]
    fn unknown_rig_asks_for_a_map() {
        let err = auto_joint_map(&named(&["a", "b", "c"]), &procedural_skeleton()).unwrap_err().to_string();
        assert!(err.contains("character skeleton matches no built-in rig") && err.contains("pass a joint map"), "{err}");
    }

    #[test]
    fn user_maps_parse_and_bad_ones_say_why() {
        let m = parse_joint_map(r#"{"hip": "root", "knee": "ltibia"}"#, "map.json").unwrap();
        assert_eq!(m.pairs, vec![("hip".to_string(), "root".to_string()), ("knee".to_string(), "ltibia".to_string())]);
        let e = parse_joint_map(r#"{"hip": 3}"#, "map.json").unwrap_err().to_string();
        assert!(e.contains("map.json") && e.contains("'hip'") && e.contains("must be a string"), "{e}");
        let e = parse_joint_map("[1, 2]", "map.json").unwrap_err().to_string();
        assert!(e.contains("JSON object"), "{e}");
        let e = parse_joint_map("{\"a\": \n", "map.json").unwrap_err().to_string();
        assert!(e.starts_with("map.json:"), "{e}");
    }
}
