//! The preview rasteriser: coverage (top-left rule, no gaps or overlaps), depth order, clipping,
//! determinism across thread counts, blank detection and input validation.

use dermis::render::{count_pixels_unlike, is_blank, render_frames, render_image, to_rgb8, Camera, Floor, Lights, RenderOptions};
use glam::Vec3;

const BG: Vec3 = Vec3::new(0.0, 0.0, 0.0);

/// 64×64 image, unlit (vertex colours come out exactly), black background, no culling.
/// The camera at `z = 1` looks down −Z with a 90° field of view, so the focal length is 32
/// pixels and a point `(x, y, 0)` lands at pixel coordinates `(32 + 32x, 32 − 32y)`.
fn flat_options() -> (Camera, RenderOptions) {
    let camera = Camera { fov_y_deg: 90.0, ..Camera::look_at(Vec3::Z, Vec3::ZERO) };
    let options = RenderOptions {
        width: 64,
        height: 64,
        background: BG,
        floor: None,
        cull_backfaces: false,
        lights: Lights { ambient: 1.0, headlight: 0.0, fill: 0.0, ..Lights::default() },
    };
    (camera, options)
}

/// World point on the `z = 0` plane that projects to screen position `(sx, sy)`.
fn at_screen(sx: f32, sy: f32) -> Vec3 {
    Vec3::new((sx - 32.0) / 32.0, (32.0 - sy) / 32.0, 0.0)
}

fn draw(positions: &[Vec3], faces: &[[u32; 3]], color: Vec3) -> Vec<u8> {
    let (camera, options) = flat_options();
    render_image(positions, faces, &vec![color; positions.len()], &camera, &options).unwrap()
}

fn lit(rgb: &[u8]) -> usize {
    count_pixels_unlike(rgb, to_rgb8(BG))
}

#[test]
fn square_on_pixel_centres_covers_exactly_its_pixels() {
    // A square whose sides run exactly through pixel centres 16.5 .. 48.5: the top-left rule
    // takes the left column and top row, leaves the right column and bottom row, so the two
    // triangles cover columns and rows 16..47: 32 × 32 pixels, each exactly once.
    let p = [at_screen(16.5, 16.5), at_screen(48.5, 16.5), at_screen(48.5, 48.5), at_screen(16.5, 48.5)];
    let (a, b) = ([[0u32, 3, 2]], [[0u32, 2, 1]]);
    let img_a = draw(&p, &a, Vec3::ONE);
    let img_b = draw(&p, &b, Vec3::ONE);
    let both = draw(&p, &[a[0], b[0]], Vec3::ONE);
    assert_eq!(lit(&both), 32 * 32);
    assert_eq!(lit(&img_a) + lit(&img_b), 32 * 32, "the shared diagonal is drawn by exactly one triangle");
    for y in 0..64 {
        for x in 0..64 {
            let inside = (16..48).contains(&x) && (16..48).contains(&y);
            assert_eq!(both[3 * (y * 64 + x)] == 255, inside, "pixel ({x}, {y})");
        }
    }
}

#[test]
fn triangle_covers_the_pixels_whose_centres_it_contains() {
    // A right triangle with legs on pixel boundaries: (10,10) (30,10) (10,30). Pixel (x, y) has
    // its centre inside when x+0.5 >= 10, y+0.5 >= 10 and (x+0.5) + (y+0.5) < 40; centres on the
    // hypotenuse (x + y = 39) belong to a right/bottom edge, so they are left out.
    let p = [at_screen(10.0, 10.0), at_screen(30.0, 10.0), at_screen(10.0, 30.0)];
    let img = draw(&p, &[[0, 2, 1]], Vec3::ONE);
    let mut expected = 0;
    for y in 0..64usize {
        for x in 0..64usize {
            let inside = x >= 10 && y >= 10 && x + y < 39;
            expected += inside as usize;
            assert_eq!(img[3 * (y * 64 + x)] == 255, inside, "pixel ({x}, {y})");
        }
    }
    assert_eq!(lit(&img), expected);
}

/// A grid of jittered vertices spanning more than the screen, two triangles per cell.
fn jittered_grid(cells: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut state = 0x2545_f491_u32;
    let mut rand = move || {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        state as f32 / u32::MAX as f32
    };
    let step = 80.0 / cells as f32;
    let mut positions = Vec::new();
    for j in 0..=cells {
        for i in 0..=cells {
            let inner = i > 0 && j > 0 && i < cells && j < cells;
            let jitter = if inner { (rand() - 0.5) * 0.6 * step } else { 0.0 };
            let jitter2 = if inner { (rand() - 0.5) * 0.6 * step } else { 0.0 };
            positions.push(at_screen(-8.0 + i as f32 * step + jitter, -8.0 + j as f32 * step + jitter2));
        }
    }
    let row = cells as u32 + 1;
    let mut faces = Vec::new();
    for j in 0..cells as u32 {
        for i in 0..cells as u32 {
            let a = j * row + i;
            faces.push([a, a + row, a + 1]);
            faces.push([a + 1, a + row, a + row + 1]);
        }
    }
    (positions, faces)
}

#[test]
fn a_mesh_covering_the_screen_leaves_no_gap_and_no_overlap() {
    let (positions, faces) = jittered_grid(9);
    let all = draw(&positions, &faces, Vec3::ONE);
    assert_eq!(lit(&all), 64 * 64, "a gap between triangles");
    let per_triangle: usize = faces.iter().map(|f| lit(&draw(&positions, std::slice::from_ref(f), Vec3::ONE))).sum();
    assert_eq!(per_triangle, 64 * 64, "triangles sharing an edge both drew a pixel");
}

#[test]
fn nearer_triangle_hides_farther_one_in_either_order() {
    let (camera, options) = flat_options();
    // Red at z = 0 (distance 1), blue at z = -1 (distance 2) and larger; both cover the centre.
    let red = [Vec3::new(-0.5, -0.5, 0.0), Vec3::new(0.5, -0.5, 0.0), Vec3::new(0.0, 0.5, 0.0)];
    let blue = [Vec3::new(-3.0, -3.0, -1.0), Vec3::new(3.0, -3.0, -1.0), Vec3::new(0.0, 3.0, -1.0)];
    let colors = [[Vec3::X; 3], [Vec3::Z; 3]].concat();
    for (positions, faces) in [([red, blue].concat(), [[0u32, 1, 2], [3, 4, 5]]), ([blue, red].concat(), [[3u32, 4, 5], [0, 1, 2]])] {
        let colors = if positions[0] == red[0] { colors.clone() } else { [[Vec3::Z; 3], [Vec3::X; 3]].concat() };
        let img = render_image(&positions, &faces, &colors, &camera, &options).unwrap();
        let centre = 3 * (32 * 64 + 32);
        assert_eq!(&img[centre..centre + 3], &[255, 0, 0], "the near red triangle must win");
        // Outside the red one but inside the blue one, blue shows.
        let side = 3 * (32 * 64 + 12);
        assert_eq!(&img[side..side + 3], &[0, 0, 255]);
    }
}

#[test]
fn back_faces_are_culled_when_asked() {
    let (camera, mut options) = flat_options();
    let p = [at_screen(10.0, 10.0), at_screen(30.0, 10.0), at_screen(10.0, 30.0)];
    let c = [Vec3::ONE; 3];
    options.cull_backfaces = true;
    // [0, 2, 1] is counter-clockwise seen from the camera (+Z): a front face.
    assert!(!is_blank(&render_image(&p, &[[0, 2, 1]], &c, &camera, &options).unwrap()));
    assert!(is_blank(&render_image(&p, &[[0, 1, 2]], &c, &camera, &options).unwrap()));
}

#[test]
fn triangles_through_the_eye_plane_are_clipped() {
    // A ground quad from far behind the eye to far ahead: it must fill the lower half of the
    // image (below the horizon) and nothing above it, without panicking.
    let (camera, mut options) = flat_options();
    options.cull_backfaces = false;
    let y = -0.5;
    let p = [Vec3::new(-50.0, y, 20.0), Vec3::new(50.0, y, 20.0), Vec3::new(50.0, y, -500.0), Vec3::new(-50.0, y, -500.0)];
    let img = render_image(&p, &[[0, 1, 2], [0, 2, 3]], &[Vec3::ONE; 4], &camera, &options).unwrap();
    let rows_lit: Vec<usize> = (0..64).map(|r| lit(&img[r * 64 * 3..(r + 1) * 64 * 3])).collect();
    assert!(rows_lit[..32].iter().all(|&n| n == 0), "above the horizon: {rows_lit:?}");
    assert!(rows_lit[40..].iter().all(|&n| n == 64), "near ground: {rows_lit:?}");
}

/// A UV sphere of radius `r` at `center`: `(rings + 1) * (segments + 1)` vertices.
fn sphere(center: Vec3, r: f32, rings: u32, segments: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut positions = Vec::new();
    for i in 0..=rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..=segments {
            let phi = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
            positions.push(center + r * Vec3::new(theta.sin() * phi.cos(), theta.cos(), -theta.sin() * phi.sin()));
        }
    }
    let row = segments + 1;
    let mut faces = Vec::new();
    for i in 0..rings {
        for j in 0..segments {
            let a = i * row + j;
            faces.push([a, a + row, a + 1]);
            faces.push([a + 1, a + row, a + row + 1]);
        }
    }
    (positions, faces)
}

#[test]
fn identical_images_whatever_the_thread_count() {
    let (positions, faces) = sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 40, 80);
    let frames = 3;
    let all: Vec<Vec3> = (0..frames).flat_map(|f| positions.iter().map(move |p| *p + Vec3::new(0.1 * f as f32, 0.0, 0.0))).collect();
    let colors: Vec<Vec3> = positions.iter().map(|p| (*p * 0.5 + 0.5).clamp(Vec3::ZERO, Vec3::ONE)).collect();
    let camera = Camera::framing(Vec3::new(0.0, 1.0, 0.0), 1.2, 30.0, 15.0, 40.0, 4.0 / 3.0);
    let options = RenderOptions { width: 160, height: 120, floor: Some(Floor::under(0.0, Vec3::Y, 1.0)), ..RenderOptions::default() };
    let render = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut out = vec![0u8; frames * options.frame_bytes()];
        pool.install(|| render_frames(&all, frames, &faces, &colors, &[camera], &options, &mut out)).unwrap();
        out
    };
    let one = render(1);
    assert_eq!(one, render(2));
    assert_eq!(one, render(5));
    // The frames differ (the sphere moves) and none is blank.
    let fb = options.frame_bytes();
    assert_ne!(one[..fb], one[fb..2 * fb]);
    assert!(one.chunks(fb).all(|f| !is_blank(f)));
}

/// The floor is drawn once per view and kept for later frames and calls: an image must not
/// depend on what was rendered before it, nor on whether it is rendered alone or in a clip.
#[test]
fn images_do_not_depend_on_what_was_rendered_before() {
    let (positions, faces) = sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 30, 60);
    let colors = vec![Vec3::new(0.8, 0.6, 0.5); positions.len()];
    let a = Camera::framing(Vec3::new(0.0, 1.0, 0.0), 1.2, 30.0, 15.0, 40.0, 4.0 / 3.0);
    let b = Camera::framing(Vec3::new(0.0, 1.0, 0.0), 1.2, -60.0, 25.0, 40.0, 4.0 / 3.0);
    let floor = Floor::under(0.0, Vec3::Y, 1.0);
    let options = RenderOptions { width: 120, height: 90, floor: Some(floor), ..RenderOptions::default() };
    let still = |camera: &Camera, options: &RenderOptions| render_image(&positions, &faces, &colors, camera, options).unwrap();
    let first_a = still(&a, &options);
    let only_b = still(&b, &options);
    assert_ne!(first_a, only_b);
    assert_eq!(first_a, still(&a, &options));
    // Another floor, image size or background under the same camera is another view.
    let no_shadow = RenderOptions { floor: Some(Floor { shadow: 0.0, ..floor }), ..options.clone() };
    assert_ne!(still(&a, &no_shadow), first_a);
    let larger = RenderOptions { width: 160, height: 120, ..options.clone() };
    assert_eq!(still(&a, &larger).len(), larger.frame_bytes());
    let dark = RenderOptions { background: Vec3::splat(0.1), ..options.clone() };
    assert_ne!(still(&a, &dark), first_a);
    assert_eq!(first_a, still(&a, &options));
    // One call, a camera per frame, alternating views.
    let clip: Vec<Vec3> = (0..4).flat_map(|_| positions.iter().copied()).collect();
    let mut out = vec![0u8; 4 * options.frame_bytes()];
    render_frames(&clip, 4, &faces, &colors, &[a, b, a, b], &options, &mut out).unwrap();
    let fb = options.frame_bytes();
    for (f, expected) in [&first_a, &only_b, &first_a, &only_b].into_iter().enumerate() {
        assert_eq!(&out[f * fb..(f + 1) * fb], &expected[..], "frame {f}");
    }
}

#[test]
fn sphere_lands_where_the_camera_looks_and_the_floor_shows_below() {
    let (positions, faces) = sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 24, 48);
    let colors = vec![Vec3::new(0.9, 0.2, 0.2); positions.len()];
    let camera = Camera::framing(Vec3::new(0.0, 1.0, 0.0), 1.0, 0.0, 20.0, 40.0, 4.0 / 3.0);
    let mut options = RenderOptions { width: 160, height: 120, ..RenderOptions::default() };
    let img = render_image(&positions, &faces, &colors, &camera, &options).unwrap();
    if let Ok(path) = std::env::var("DERMIS_DUMP_PPM") {
        let mut ppm = "P6 160 120 255\n".to_string().into_bytes();
        ppm.extend_from_slice(&img);
        std::fs::write(path, ppm).unwrap();
    }
    let px = |img: &[u8], x: usize, y: usize| [img[3 * (y * 160 + x)], img[3 * (y * 160 + x) + 1], img[3 * (y * 160 + x) + 2]];
    // Centre pixel is red-dominant (the sphere); corners are background.
    let red = |p: [u8; 3]| p[0] as u16 > 2 * p[1] as u16 && p[0] > 100;
    assert!(red(px(&img, 80, 60)), "centre {:?}", px(&img, 80, 60));
    assert_eq!(px(&img, 0, 0), to_rgb8(options.background));
    assert_eq!(px(&img, 159, 119), to_rgb8(options.background));
    // The sphere fills about 90% of the height: its red rows span most of the image.
    let red_rows = (0..120).filter(|&y| (0..160).any(|x| red(px(&img, x, y)))).count();
    assert!((90..=115).contains(&red_rows), "{red_rows} rows");
    // With a floor, the bottom corners turn to floor colours and the sphere's contact shadow is
    // darker than the floor further out.
    options.floor = Some(Floor::under(0.0, Vec3::Y, 1.0));
    let with_floor = render_image(&positions, &faces, &colors, &camera, &options).unwrap();
    assert_ne!(px(&with_floor, 2, 117), to_rgb8(options.background));
    assert_eq!(px(&with_floor, 2, 2), to_rgb8(options.background), "sky stays background");
    let mut no_shadow = options.clone();
    if let Some(f) = no_shadow.floor.as_mut() {
        f.shadow = 0.0;
    }
    let plain = render_image(&positions, &faces, &colors, &camera, &no_shadow).unwrap();
    let sum = |img: &[u8]| img.iter().map(|&b| b as u64).sum::<u64>();
    assert!(sum(&with_floor) < sum(&plain), "the contact shadow darkens the floor");
}

#[test]
fn blank_detection() {
    let (positions, faces) = sphere(Vec3::ZERO, 1.0, 8, 16);
    let colors = vec![Vec3::ONE; positions.len()];
    let options = RenderOptions { width: 32, height: 24, ..RenderOptions::default() };
    let looking = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO);
    let away = Camera::look_at(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, 10.0));
    assert!(!is_blank(&render_image(&positions, &faces, &colors, &looking, &options).unwrap()));
    assert!(is_blank(&render_image(&positions, &faces, &colors, &away, &options).unwrap()));
    assert!(is_blank(&[]));
    assert!(!is_blank(&[1, 2, 3, 1, 2, 4]));
}

#[test]
fn bad_input_is_named() {
    let (camera, options) = flat_options();
    let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let c = [Vec3::ONE; 3];
    let err = |r: dermis::Result<Vec<u8>>| r.unwrap_err().to_string();
    assert!(err(render_image(&p, &[[0, 1, 3]], &c, &camera, &options)).contains("faces[0, 2]"));
    let nan = [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
    assert!(err(render_image(&nan, &[[0, 1, 2]], &c, &camera, &options)).contains("positions[1]"));
    assert!(err(render_image(&p, &[[0, 1, 2]], &c[..2], &camera, &options)).contains("colours"));
    let bad_color = [Vec3::ONE, Vec3::splat(f32::INFINITY), Vec3::ONE];
    assert!(err(render_image(&p, &[[0, 1, 2]], &bad_color, &camera, &options)).contains("colors[1]"));
    let stuck = Camera { eye: Vec3::ZERO, ..camera };
    assert!(err(render_image(&p, &[[0, 1, 2]], &c, &stuck, &options)).contains("coincide"));
    let zero = RenderOptions { width: 0, ..options.clone() };
    assert!(err(render_image(&p, &[[0, 1, 2]], &c, &camera, &zero)).contains("width"));
    let mut out = vec![0u8; 10];
    let e = render_frames(&p, 1, &[[0, 1, 2]], &c, &[camera], &options, &mut out).unwrap_err();
    assert!(e.to_string().contains("output"));
    assert!(out.iter().all(|&b| b == 0), "output untouched on error");
    let e = render_frames(&p, 2, &[[0, 1, 2]], &c, &[camera], &options, &mut out).unwrap_err();
    assert!(e.to_string().contains("frames"));
    // Degenerate triangles (zero area, repeated vertices) are legal and draw nothing.
    let flat = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
    assert!(is_blank(&render_image(&flat, &[[0, 1, 2], [0, 0, 0]], &c, &camera, &options).unwrap()));
}
