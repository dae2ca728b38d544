//! Motion capture on real data: every file in shared/data/mocap parses, kinematics are
//! consistent, conversions and round trips preserve joint positions, bad input fails cleanly.

mod common;

use dermis::motion::amc::{parse_amc, AcclaimOptions};
use dermis::motion::asf::{parse_asf, read_asf};
use dermis::motion::bvh::{parse_bvh, write_bvh_string};
use dermis::motion::{acclaim_to_bvh, read_acclaim, read_bvh, Motion};
use glam::{DMat3, DVec3};
use proptest::prelude::*;

const BVH_FILES: [&str; 6] = ["131_01", "131_02", "scaled_131_01", "walk1", "dance1", "zombieWalk1"];
const ACCLAIM: [(&str, &str, usize); 4] =
    [("zombie", "zombie", 1558), ("lambada", "lambada", 2180), ("backflip", "backflip", 247), ("charleston", "charleston1", 506)];

fn bvh_path(name: &str) -> std::path::PathBuf {
    common::data_file(&format!("mocap/bvh/{name}.bvh"))
}

fn acclaim(asf: &str, amc: &str, to_metres: bool) -> dermis::motion::Acclaim {
    let opts = AcclaimOptions { to_metres, ..Default::default() };
    read_acclaim(common::data_file(&format!("mocap/asf-amc/{asf}.asf")), common::data_file(&format!("mocap/asf-amc/{amc}.amc")), &opts).unwrap()
}

/// Every joint's distance to its parent is the same in every frame (rigid bones).
fn assert_bone_lengths_constant(m: &Motion, what: &str) {
    let j = m.skeleton.len();
    let p = m.joint_positions();
    let rest = m.skeleton.rest_positions();
    for f in 0..m.num_frames() {
        for k in 0..j {
            if let Some(par) = m.skeleton.parents[k] {
                let len = (p[f * j + k] - p[f * j + par]).length();
                let want = (rest[k] - rest[par]).length();
                assert!((len - want).abs() < 1e-9, "{what}: frame {f}, joint {}: bone length {len} vs rest {want}", m.skeleton.names[k]);
            }
        }
    }
}

fn max_position_gap(a: &Motion, b: &Motion) -> f64 {
    assert_eq!(a.local.len(), b.local.len());
    a.joint_positions().iter().zip(b.joint_positions()).map(|(x, y)| (*x - y).length()).fold(0.0, f64::max)
}

#[test]
fn every_bvh_file_parses_with_constant_bone_lengths() {
    let expect = [(31, 994, 120.0), (31, 1247, 120.0), (31, 995, 120.0), (75, 14, 24.0), (75, 1, 24.0), (75, 31, 24.0)];
    for (name, (joints, frames, fps)) in BVH_FILES.iter().zip(expect) {
        let bvh = read_bvh(bvh_path(name)).unwrap();
        let m = &bvh.motion;
        assert_eq!((m.skeleton.len(), m.num_frames()), (joints, frames), "{name}");
        assert!((m.fps - fps).abs() < 0.01, "{name}: fps {}", m.fps);
        assert!(bvh.warnings.is_empty(), "{name}: {:?}", bvh.warnings);
        assert_bone_lengths_constant(m, name);
    }
    let walk = read_bvh(bvh_path("walk1")).unwrap();
    assert_eq!(walk.layout.end_sites.len(), 16);
    assert_eq!(walk.layout.num_channels(), 228);
    assert_eq!(read_bvh(bvh_path("131_01")).unwrap().layout.num_channels(), 96);
}

#[test]
fn every_acclaim_pair_parses_with_constant_bone_lengths() {
    for (asf, amc, frames) in ACCLAIM {
        let acc = acclaim(asf, amc, false);
        assert_eq!(acc.motion.skeleton.len(), 31, "{asf}");
        assert_eq!(acc.motion.num_frames(), frames, "{amc}");
        assert_eq!(acc.motion.fps, 120.0);
        assert_eq!(acc.asf.length_scale, 0.45);
        assert_eq!(acc.frame_numbers.first(), Some(&1));
        assert_eq!(acc.frame_numbers.last(), Some(&frames));
        assert!(acc.warnings.is_empty(), "{:?}", acc.warnings);
        let dofs: usize = acc.asf.root.order.len() + acc.asf.bones.iter().map(|b| b.dof.len()).sum::<usize>();
        assert_eq!(dofs, 62, "{asf}");
        assert_bone_lengths_constant(&acc.motion, amc);
    }
}

#[test]
fn to_metres_scales_lengths_by_the_cmu_factor() {
    let raw = acclaim("zombie", "zombie", false);
    let m = acclaim("zombie", "zombie", true);
    let k = (1.0 / 0.45) * 2.54 / 100.0;
    assert!((m.unit_scale - k).abs() < 1e-15);
    for (a, b) in raw.motion.joint_positions().iter().zip(m.motion.joint_positions()) {
        assert!((*a * k - b).length() < 1e-9);
    }
    // A person: rest pose from toes to head between 1.4 and 2.1 m.
    let rest = m.motion.skeleton.rest_positions();
    let (lo, hi) = rest.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| (lo.min(p.y), hi.max(p.y)));
    assert!((1.4..2.1).contains(&(hi - lo)), "height {}", hi - lo);
}

#[test]
fn acclaim_to_bvh_keeps_joint_positions() {
    for (asf, amc, _) in ACCLAIM {
        for to_metres in [false, true] {
            let acc = acclaim(asf, amc, to_metres);
            let layout = acclaim_to_bvh(&acc);
            assert_eq!(layout.end_sites.len(), 7, "leaf bones: 2 toes, 2 fingers, 2 thumbs, head");
            let text = write_bvh_string(&acc.motion, Some(&layout)).unwrap();
            let back = parse_bvh(text.as_bytes(), "converted.bvh").unwrap();
            assert_eq!(back.motion.skeleton.names, acc.motion.skeleton.names);
            assert_eq!(back.motion.skeleton.parents, acc.motion.skeleton.parents);
            let gap = max_position_gap(&back.motion, &acc.motion);
            assert!(gap < 1e-6, "{amc} (metres {to_metres}): positions differ by {gap}");
            // World rotations too, so that the bone frames (and end sites) follow.
            for (a, b) in back.motion.world_transforms().iter().zip(acc.motion.world_transforms()) {
                assert!((DMat3::from_mat4(*a) - DMat3::from_mat4(b)).abs_diff_eq(DMat3::ZERO, 1e-9));
            }
        }
    }
}

#[test]
fn bvh_round_trip_reproduces_every_local_transform() {
    for name in BVH_FILES {
        let bvh = read_bvh(bvh_path(name)).unwrap();
        let text = write_bvh_string(&bvh.motion, Some(&bvh.layout)).unwrap();
        let back = parse_bvh(text.as_bytes(), "rt.bvh").unwrap();
        assert_eq!(back.layout, bvh.layout, "{name}");
        assert_eq!(back.motion.skeleton, bvh.motion.skeleton, "{name}");
        assert!((back.motion.fps - bvh.motion.fps).abs() < 1e-9);
        for (a, b) in back.motion.local.iter().zip(&bvh.motion.local) {
            assert!(a.abs_diff_eq(*b, 1e-6), "{name}");
        }
        assert!(max_position_gap(&back.motion, &bvh.motion) < 1e-6, "{name}");
        // Written twice, the text is stable.
        assert_eq!(write_bvh_string(&back.motion, Some(&back.layout)).unwrap(), text, "{name}");
    }
}

#[test]
fn scaled_131_01_matches_131_01_as_matrices() {
    // Data README: positions and offsets ×0.056444, rotations equal as matrices (5e-4) although
    // 12 frames have different Euler triples; one extra (repeated) last frame.
    let a = read_bvh(bvh_path("131_01")).unwrap().motion;
    let b = read_bvh(bvh_path("scaled_131_01")).unwrap().motion;
    assert_eq!(a.skeleton.names, b.skeleton.names);
    let j = a.skeleton.len();
    let (pa, pb) = (a.joint_positions(), b.joint_positions());
    let (wa, wb) = (a.world_transforms(), b.world_transforms());
    let mut worst_rot = 0.0f64;
    for i in 0..a.local.len() {
        let d = DMat3::from_mat4(wa[i]) - DMat3::from_mat4(wb[i]);
        worst_rot = worst_rot.max(d.to_cols_array().iter().fold(0.0, |m, x| m.max(x.abs())));
        assert!((pa[i] * 0.056444 - pb[i]).length() < 2e-3, "frame {}, joint {}", i / j, i % j);
    }
    assert!(worst_rot < 2e-3, "world rotations differ by {worst_rot}");
}

#[test]
fn amc_errors_name_file_line_and_bone() {
    let asf = read_asf(common::data_file("mocap/asf-amc/zombie.asf")).unwrap();
    let amc = std::fs::read_to_string(common::data_file("mocap/asf-amc/zombie.amc")).unwrap();
    let mut lines: Vec<&str> = amc.lines().collect();
    let target = lines.iter().rposition(|l| l.starts_with("lfemur ")).unwrap();
    let short: String = lines[target].rsplit_once(' ').unwrap().0.to_string();
    lines[target] = &short;
    let bad = lines.join("\n");
    let e = parse_amc(bad.as_bytes(), "zombie.amc", asf, &AcclaimOptions::default()).unwrap_err().to_string();
    assert_eq!(e, format!("zombie.amc:{}: bone 'lfemur' expects 3 values, found 2", target + 1));
}

#[test]
fn hostile_frame_counts_fail_without_huge_allocations() {
    let text = std::fs::read_to_string(bvh_path("131_01")).unwrap();
    let cut = text.find("MOTION").unwrap();
    let hostile = format!("{}MOTION\nFrames: 999999999\nFrame Time: 0.01\n1 2 3\n", &text[..cut]);
    let e = parse_bvh(hostile.as_bytes(), "h.bvh").unwrap_err().to_string();
    assert!(e.contains("file ends in frame 1 of 999999999"), "{e}");
    let huge = format!("{}MOTION\nFrames: 99999999999999999999999\nFrame Time: 0.01\n", &text[..cut]);
    assert!(parse_bvh(huge.as_bytes(), "h.bvh").unwrap_err().to_string().contains("expected a frame count"));
    let bad_time = format!("{}MOTION\nFrames: 0\nFrame Time: -1\n", &text[..cut]);
    assert!(parse_bvh(bad_time.as_bytes(), "h.bvh").unwrap_err().to_string().contains("positive frame time"));
    // A file that declares no frames is a valid, empty motion.
    let empty = format!("{}MOTION\nFrames: 0\nFrame Time: 0.01\n", &text[..cut]);
    assert_eq!(parse_bvh(empty.as_bytes(), "e.bvh").unwrap().motion.num_frames(), 0);
}

#[test]
fn sample_motion_is_sane() {
    let m = dermis::motion::sample::sample_motion().unwrap();
    assert_eq!((m.skeleton.len(), m.num_frames(), m.fps), (9, 9, 4.0));
    assert_bone_lengths_constant(&m, "sample");
    // The hips start 0.9 m up and walk 1.1 m along +z.
    let p = m.joint_positions();
    assert!((p[0] - DVec3::new(0.0, 0.9, 0.0)).length() < 1e-12);
    assert!((p[8 * 9] - DVec3::new(0.0, 0.9, 1.1)).length() < 1e-12);
}

/// Byte-level mutations of a real file: replace, insert, delete, truncate.
fn mutate(mut data: Vec<u8>, edits: &[(u8, usize, u8)]) -> Vec<u8> {
    const NASTY: &[u8] = b"0123456789.-+eE nan inf\n\r\t{}:#()XYZ";
    for &(kind, at, byte) in edits {
        if data.is_empty() {
            break;
        }
        let at = at % data.len();
        let b = NASTY[byte as usize % NASTY.len()];
        match kind % 4 {
            0 => data[at] = b,
            1 => data.insert(at, b),
            2 => {
                data.remove(at);
            }
            _ => data.truncate(at),
        }
    }
    data
}

fn head(path: std::path::PathBuf, n: usize) -> Vec<u8> {
    let d = std::fs::read(path).unwrap();
    d[..n.min(d.len())].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn parsers_never_panic_on_random_bytes(data in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = parse_bvh(&data, "r.bvh");
        let _ = parse_asf(&data, "r.asf");
        let asf = parse_asf(dermis::motion::sample::SAMPLE_ASF.as_bytes(), "s.asf").unwrap();
        let _ = parse_amc(&data, "r.amc", asf, &AcclaimOptions::default());
    }

    #[test]
    fn parsers_never_panic_on_mutated_real_files(edits in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..12)) {
        let bvh = mutate(head(bvh_path("walk1"), 24_000), &edits);
        if let Ok(b) = parse_bvh(&bvh, "m.bvh") {
            let _ = write_bvh_string(&b.motion, Some(&b.layout));
        }
        let asf_bytes = mutate(std::fs::read(common::data_file("mocap/asf-amc/backflip.asf")).unwrap(), &edits);
        let asf = parse_asf(&asf_bytes, "m.asf");
        let good = parse_asf(&std::fs::read(common::data_file("mocap/asf-amc/backflip.asf")).unwrap(), "b.asf").unwrap();
        let amc = mutate(head(common::data_file("mocap/asf-amc/backflip.amc"), 16_000), &edits);
        let _ = parse_amc(&amc, "m.amc", asf.unwrap_or(good), &AcclaimOptions::default());
    }
}
