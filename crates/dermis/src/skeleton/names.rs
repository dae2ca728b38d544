//! What a joint's name says, as evidence for [`super::roles`]: a body part word, a side, and
//! whether it names a control bone or an end tip.
//!
//! Names are normalised first: lower case, a namespace (`mixamorig:`) and rig prefixes
//! (`DEF-`, `ORG-`, `CC_Base_`, `b_`, `Bip01`, …) dropped, then split into tokens at
//! separators, case changes and digits. Side tokens are found in every position (`thigh.L`,
//! `L_Arm`, `UpperArmL`, `calf_l`, `LeftUpLeg`, CMU's glued `lfemur`), and part words through
//! synonyms (thigh/upleg/upperleg/femur, shin/calf/lowerleg/tibia/knee/leg, …).

/// Body side named by a joint (the character's own left or right).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// The character's left.
    Left,
    /// The character's right.
    Right,
}

impl Side {
    /// `"L"` or `"R"`.
    pub fn letter(self) -> &'static str {
        match self {
            Side::Left => "L",
            Side::Right => "R",
        }
    }

    /// The other side.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// A body part a name can mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Word {
    Pelvis,
    Spine,
    Neck,
    Head,
    /// `hip`: the pelvis side bone in some rigs, the thigh in others (CMU BVH `LeftHip`).
    Hip,
    Thigh,
    Shin,
    Foot,
    Toe,
    Clavicle,
    /// `shoulder`: the clavicle in most rigs, the upper arm in CMU BVH (`LeftShoulder`).
    Shoulder,
    UpperArm,
    Forearm,
    Hand,
    Finger(Finger),
    /// Parts that are no role: ears, eyes, jaw, tail, hair, weapon, …
    Other,
}

/// A finger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Finger {
    Thumb,
    Index,
    Middle,
    Ring,
    Pinky,
}

impl Finger {
    /// Lower-case name: `thumb`, `index`, …
    pub fn as_str(self) -> &'static str {
        match self {
            Finger::Thumb => "thumb",
            Finger::Index => "index",
            Finger::Middle => "middle",
            Finger::Ring => "ring",
            Finger::Pinky => "pinky",
        }
    }
}

/// What a name says.
#[derive(Debug, Clone, PartialEq)]
pub struct NameInfo {
    /// The side it names, if any.
    pub side: Option<Side>,
    /// The part it names, if any.
    pub word: Option<Word>,
    /// A control, IK or pole bone (`ik_foot_l`, `PoleTarget.L`, `ctrl_hand`, `PT.L`).
    pub control: bool,
    /// An end tip (`Head_end`, `HeadTop_End`, `Fingers.L_end`, `nub`): marks where a bone ends.
    pub tip: bool,
    /// A twist or helper joint (`upperarm_twist_01_l`, `forearm_roll`).
    pub twist: bool,
}

/// Rig prefixes dropped before anything else (after the namespace, lower case).
const PREFIXES: &[&str] = &["def-", "def_", "org-", "org_", "mch-", "cc_base_", "bip001", "bip01", "bip", "b_", "bn_", "jnt_", "j_", "mixamorig", "skeleton_"];

/// Part words, longest spellings first where one contains another (`forearm` before `arm`).
const WORDS: &[(&str, Word)] = &[
    ("thumb", Word::Finger(Finger::Thumb)),
    ("index", Word::Finger(Finger::Index)),
    ("middle", Word::Finger(Finger::Middle)),
    ("ring", Word::Finger(Finger::Ring)),
    ("pinky", Word::Finger(Finger::Pinky)),
    ("little", Word::Finger(Finger::Pinky)),
    ("upperleg", Word::Thigh),
    ("upleg", Word::Thigh),
    ("thigh", Word::Thigh),
    ("femur", Word::Thigh),
    ("lowerleg", Word::Shin),
    ("loleg", Word::Shin),
    ("calf", Word::Shin),
    ("shin", Word::Shin),
    ("tibia", Word::Shin),
    ("knee", Word::Shin),
    ("upperarm", Word::UpperArm),
    ("uparm", Word::UpperArm),
    ("humerus", Word::UpperArm),
    ("forearm", Word::Forearm),
    ("lowerarm", Word::Forearm),
    ("loarm", Word::Forearm),
    ("elbow", Word::Forearm),
    ("radius", Word::Forearm),
    ("ulna", Word::Forearm),
    ("clavicle", Word::Clavicle),
    ("collar", Word::Clavicle),
    ("shoulder", Word::Shoulder),
    ("toe", Word::Toe),
    ("ball", Word::Toe),
    ("foot", Word::Foot),
    ("ankle", Word::Foot),
    ("finger", Word::Finger(Finger::Middle)),
    ("hand", Word::Hand),
    ("wrist", Word::Hand),
    ("palm", Word::Hand),
    ("fist", Word::Hand),
    ("neck", Word::Neck),
    ("head", Word::Head),
    ("pelvis", Word::Pelvis),
    ("hips", Word::Pelvis),
    ("hip", Word::Hip),
    ("spine", Word::Spine),
    ("chest", Word::Spine),
    ("torso", Word::Spine),
    ("abdomen", Word::Spine),
    ("thorax", Word::Spine),
    ("back", Word::Spine),
    ("waist", Word::Spine),
    ("belly", Word::Spine),
    ("leg", Word::Shin),
    ("arm", Word::UpperArm),
    ("ear", Word::Other),
    ("eye", Word::Other),
    ("jaw", Word::Other),
    ("tongue", Word::Other),
    ("tail", Word::Other),
    ("hair", Word::Other),
    ("weapon", Word::Other),
];

/// Splits a name into lower-case tokens at separators, lower→upper case changes and
/// letter/digit boundaries: `LeftUpLeg` → `left up leg`, `spine_01` → `spine 01`.
fn tokens(name: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut prev: Option<char> = None;
    for c in name.chars() {
        let boundary = match prev {
            _ if !c.is_alphanumeric() => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                prev = None;
                continue;
            }
            Some(p) => (p.is_lowercase() && c.is_uppercase()) || (p.is_ascii_digit() != c.is_ascii_digit()),
            None => false,
        };
        if boundary && !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        cur.extend(c.to_lowercase());
        prev = Some(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn side_token(t: &str) -> Option<Side> {
    match t {
        "l" | "left" | "lt" => Some(Side::Left),
        "r" | "right" | "rt" => Some(Side::Right),
        _ => None,
    }
}

/// The first part word found in `text` (letters only, side tokens removed).
fn find_word(text: &str) -> Option<Word> {
    WORDS.iter().find(|(w, _)| text.contains(w)).map(|&(_, w)| w)
}

/// What `name` says (see the module docs).
pub fn read_name(name: &str) -> NameInfo {
    let mut original: &str = name.rsplit(':').next().unwrap_or(name);
    for p in PREFIXES {
        let n = p.len();
        if original.len() > n && original.is_char_boundary(n) && original[..n].eq_ignore_ascii_case(p) {
            original = &original[n..];
            break;
        }
    }
    let toks = tokens(original);
    let mut side = None;
    let mut rest: Vec<&str> = Vec::new();
    for t in &toks {
        match side_token(t) {
            Some(s) if side.is_none() => side = Some(s),
            _ => rest.push(t),
        }
    }
    let joined: String = rest.iter().copied().filter(|t| !t.chars().all(|c| c.is_ascii_digit())).collect();
    let mut word = find_word(&joined);
    // CMU's glued side letter: `lfemur`, `rhand`, `lhipjoint` (only before a known word).
    if side.is_none() {
        if let Some(first) = rest.first() {
            for (tag, s) in [('l', Side::Left), ('r', Side::Right)] {
                if let Some(tail) = first.strip_prefix(tag) {
                    if tail.len() >= 3 && WORDS.iter().any(|(w, _)| tail.starts_with(w)) {
                        side = Some(s);
                        let mut text = tail.to_string();
                        text.extend(rest[1..].iter().copied());
                        word = find_word(&text);
                    }
                }
            }
        }
    }
    let has = |t: &str| rest.contains(&t);
    let control = has("ik") || has("pole") || has("target") || has("ctrl") || has("ctl") || has("control") || has("handle") || has("pt") || has("locator") || joined.starts_with("ik") || joined.contains("pole");
    let tip = has("end") || has("nub") || has("site") || has("tip") || has("top") || joined.ends_with("end");
    let twist = has("twist") || has("roll") || has("share") || has("helper") || has("bend");
    NameInfo { side, word, control, tip, twist }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(name: &str) -> (Option<Side>, Option<Word>) {
        let i = read_name(name);
        (i.side, i.word)
    }

    #[test]
    fn sides_in_every_position() {
        use Side::*;
        assert_eq!(w("thigh.L"), (Some(Left), Some(Word::Thigh)));
        assert_eq!(w("UpperArm.R"), (Some(Right), Some(Word::UpperArm)));
        assert_eq!(w("UpperArmL"), (Some(Left), Some(Word::UpperArm)));
        assert_eq!(w("upperleg.l"), (Some(Left), Some(Word::Thigh)));
        assert_eq!(w("calf_l"), (Some(Left), Some(Word::Shin)));
        assert_eq!(w("L_Arm"), (Some(Left), Some(Word::UpperArm)));
        assert_eq!(w("l_arm"), (Some(Left), Some(Word::UpperArm)));
        assert_eq!(w("mixamorig:LeftUpLeg"), (Some(Left), Some(Word::Thigh)));
        assert_eq!(w("mixamorig:RightForeArm"), (Some(Right), Some(Word::Forearm)));
        assert_eq!(w("DEF-upper_arm.L"), (Some(Left), Some(Word::UpperArm)));
        assert_eq!(w("lfemur"), (Some(Left), Some(Word::Thigh)));
        assert_eq!(w("rhand"), (Some(Right), Some(Word::Hand)));
        assert_eq!(w("Left Knee"), (Some(Left), Some(Word::Shin)));
        assert_eq!(w("CC_Base_L_Thigh"), (Some(Left), Some(Word::Thigh)));
        assert_eq!(w("Skeleton_arm_joint_L__4_"), (Some(Left), Some(Word::UpperArm)));
        assert_eq!(w("spine_01"), (None, Some(Word::Spine)));
        assert_eq!(w("pelvis"), (None, Some(Word::Pelvis)));
        assert_eq!(w("LeftHandIndex1"), (Some(Left), Some(Word::Finger(Finger::Index))));
        assert_eq!(w("root"), (None, None));
    }

    #[test]
    fn controls_tips_and_twists() {
        assert!(read_name("ik_foot_l").control);
        assert!(read_name("PoleTarget.L").control);
        assert!(read_name("PT.L").control);
        assert!(read_name("IKBackLeg.L").control);
        assert!(!read_name("Foot.L").control);
        assert!(read_name("Head_end").tip);
        assert!(read_name("HeadTop_End").tip);
        assert!(read_name("Fingers.L_end").tip);
        assert!(!read_name("Fingers.L").tip);
        assert!(read_name("upperarm_twist_01_l").twist);
        assert!(!read_name("Spine").control && !read_name("Spine").tip);
    }
}
