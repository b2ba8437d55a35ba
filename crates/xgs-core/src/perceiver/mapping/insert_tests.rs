use nalgebra::{Point3, Translation3, UnitQuaternion};
use xgs_raster::{Gaussians, SH_C0};

use super::insert::*;
use crate::camera::Intrinsics;
use crate::depth::DepthImage;
use crate::error::Source;
use crate::perceiver::config::{MappingConfig, Sampling};
use crate::se3::Pose;

const W: u32 = 32;
const H: u32 = 24;

fn intr() -> Intrinsics {
    Intrinsics {
        fx: 40.0,
        fy: 42.0,
        cx: 15.5,
        cy: 11.5,
        width: W,
        height: H,
        distortion: None,
    }
}

fn wall(z: f32) -> DepthImage {
    DepthImage {
        width: W,
        height: H,
        data: vec![z; (W * H) as usize],
    }
}

fn rgb() -> image::RgbImage {
    image::RgbImage::from_fn(W, H, |u, v| image::Rgb([(u * 7) as u8, (v * 9) as u8, 200]))
}

fn pose() -> Pose {
    Pose::from_parts(
        Translation3::new(0.3, -0.2, 1.0),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.05),
    )
}

fn cfg(f: u32, s: Sampling) -> MappingConfig {
    MappingConfig {
        insert_downsample: f,
        insert_sampling: s,
        ..Default::default()
    }
}

static FRAME_0: Source = Source::Frame(0);

fn input<'a>(
    rgb: &'a image::RgbImage,
    depth: &'a DepthImage,
    k: &'a Intrinsics,
    pose: &'a Pose,
    rendered: Option<(&'a [f32], &'a [f32])>,
) -> InsertInput<'a> {
    InsertInput {
        rgb,
        depth,
        intrinsics: k,
        camera_to_world: pose,
        rendered,
        source: &FRAME_0,
    }
}

#[test]
fn flat_wall_back_projects_onto_the_wall() {
    let (img, d, k, p) = (rgb(), wall(2.5), intr(), pose());
    let mut g = Gaussians::default();
    let n = back_project(
        &input(&img, &d, &k, &p, None),
        &cfg(1, Sampling::Stride),
        0,
        &mut g,
    )
    .unwrap();
    assert_eq!(n, (W * H) as usize);
    assert!(g.validate().is_ok());
    let to_cam = p.inverse();
    for (i, m) in g.means.iter().enumerate() {
        let c = to_cam * Point3::new(m[0] as f64, m[1] as f64, m[2] as f64);
        assert!((c.z - 2.5).abs() < 1e-5, "{i}: z = {}", c.z);
        // And it projects back onto its own pixel.
        let (u, v) = ((i as u32 % W) as f64, (i as u32 / W) as f64);
        assert!((k.fx * c.x / c.z + k.cx - u).abs() < 1e-4);
        assert!((k.fy * c.y / c.z + k.cy - v).abs() < 1e-4);
    }
    // Isotropic scale of one pixel footprint, identity rotation, opacity 0.5, pixel colour.
    let s = (2.5 / 41.0f64).ln() as f32;
    assert!(
        g.log_scales
            .iter()
            .all(|l| l.iter().all(|x| (x - s).abs() < 1e-6))
    );
    assert!(g.quats.iter().all(|q| *q == [1.0, 0.0, 0.0, 0.0]));
    assert!(g.opacity_logits.iter().all(|&o| o == 0.0));
    let px = img.get_pixel(5, 3).0;
    let sh = g.sh[(3 * W + 5) as usize];
    for c in 0..3 {
        assert!((sh[c] * SH_C0 + 0.5 - px[c] as f32 / 255.0).abs() < 1e-6);
    }
}

#[test]
fn counts_follow_the_downsample() {
    let (img, d, k, p) = (rgb(), wall(1.0), intr(), pose());
    for f in [1u32, 2, 3, 4, 5] {
        let mut g = Gaussians::default();
        let inp = input(&img, &d, &k, &p, None);
        let n = back_project(&inp, &cfg(f, Sampling::Stride), 0, &mut g).unwrap();
        assert_eq!(n, (W.div_ceil(f) * H.div_ceil(f)) as usize, "stride {f}");
        assert_eq!(g.len(), n);
        let scale = (1.0 / 41.0 * f as f64).ln() as f32;
        assert!((g.log_scales[0][0] - scale).abs() < 1e-6);

        let mut r = Gaussians::default();
        let n = back_project(&inp, &cfg(f, Sampling::Random), 7, &mut r).unwrap();
        assert_eq!(
            n,
            ((W * H) as usize).div_ceil((f * f) as usize),
            "random {f}"
        );
        let mut again = Gaussians::default();
        back_project(&inp, &cfg(f, Sampling::Random), 7, &mut again).unwrap();
        assert_eq!(r, again, "seeded");
    }
}

#[test]
fn invalid_depth_produces_nothing() {
    let (img, k, p) = (rgb(), intr(), pose());
    let mut d = wall(0.0);
    let mut g = Gaussians::default();
    let c = cfg(1, Sampling::Stride);
    assert_eq!(
        back_project(&input(&img, &d, &k, &p, None), &c, 0, &mut g).unwrap(),
        0
    );
    d.data[0] = f32::NAN;
    d.data[1] = -1.0;
    d.data[2] = f32::INFINITY;
    d.data[3] = 1.5;
    assert_eq!(
        back_project(&input(&img, &d, &k, &p, None), &c, 0, &mut g).unwrap(),
        1
    );
    assert!(g.validate().is_ok());
}

#[test]
fn only_thin_or_wrong_depth_pixels_get_gaussians() {
    let (img, d, k, p) = (rgb(), wall(2.0), intr(), pose());
    let n = (W * H) as usize;
    let mut alpha = vec![1.0f32; n];
    let mut depth = vec![2.0f32; n];
    alpha[0] = 0.2; // thin
    alpha[1] = 0.8; // dense, depth 1.6/0.8 = 2.0: fine
    depth[1] = 1.6;
    depth[2] = 2.5; // 25% behind: wrong
    depth[3] = 2.1; // 5%: fine
    let c = cfg(1, Sampling::Stride);
    let m = insertion_mask(&input(&img, &d, &k, &p, Some((&alpha, &depth))), &c).unwrap();
    let sel: Vec<usize> = (0..n).filter(|&i| m[i]).collect();
    assert_eq!(sel, vec![0, 2]);
}

#[test]
fn size_mismatches_are_errors() {
    let (img, k, p) = (rgb(), intr(), pose());
    let small = DepthImage {
        width: 4,
        height: 4,
        data: vec![1.0; 16],
    };
    let c = cfg(1, Sampling::Stride);
    let mut g = Gaussians::default();
    let e = back_project(&input(&img, &small, &k, &p, None), &c, 0, &mut g).unwrap_err();
    assert!(e.to_string().starts_with("frame 0: size mismatch"), "{e}");
    let d = wall(1.0);
    let short = vec![0.0f32; 5];
    let e = insertion_mask(&input(&img, &d, &k, &p, Some((&short, &short))), &c);
    assert!(e.is_err());
    let mut bad = k;
    bad.fx = f64::NAN;
    assert!(back_project(&input(&img, &d, &bad, &p, None), &c, 0, &mut g).is_err());
    assert!(g.is_empty());
}

#[test]
fn occluders_are_more_than_the_margin_in_front() {
    let g = [1.0, 0.89, 0.91, 2.0, 0.5, -1.0];
    let o = [1.0, 1.0, 1.0, 1.0, 0.0, 1.0];
    assert_eq!(
        occluder_mask(&g, &o, 0.1),
        vec![false, true, false, false, false, false]
    );
}

#[test]
fn centre_depths_sample_the_observed_depth() {
    let (k, p) = (intr(), pose());
    let mut d = wall(3.0);
    d.data[(5 * W + 7) as usize] = 1.25;
    // A point on pixel (7, 5) at 1 m, one behind the camera, one far outside the image.
    let c2w = |c: Point3<f64>| {
        let w = p * c;
        [w.x as f32, w.y as f32, w.z as f32]
    };
    let means = [
        c2w(Point3::new((7.0 - k.cx) / k.fx, (5.0 - k.cy) / k.fy, 1.0)),
        c2w(Point3::new(0.0, 0.0, -1.0)),
        c2w(Point3::new(50.0, 0.0, 1.0)),
    ];
    let (gz, obs) = centre_depths(&means, &k, &p, &d);
    assert!((gz[0] - 1.0).abs() < 1e-5 && obs[0] == 1.25);
    assert!(gz[1] < 0.0 && obs[1] == 0.0);
    assert_eq!(obs[2], 0.0);
    assert_eq!(occluder_mask(&gz, &obs, 0.1), vec![true, false, false]);
}

#[test]
fn prune_mask_flags_transparent_oversized_and_broken() {
    let logit = |p: f32| (p / (1.0 - p)).ln();
    let o = [logit(0.5), logit(0.001), logit(0.5), logit(0.5), f32::NAN];
    let s = [
        [0.01f32.ln(); 3],
        [0.01f32.ln(); 3],
        [0.01f32.ln(), 0.5f32.ln(), 0.01f32.ln()],
        [0.01f32.ln(), f32::NAN, 0.0],
        [0.01f32.ln(); 3],
    ];
    assert_eq!(
        prune_mask(&o, &s, 0.2, 0.005),
        vec![false, true, true, true, true]
    );
}

fn sample_map(n: usize, degree: u32, channels: u32) -> Gaussians {
    let mut g = Gaussians {
        sh_degree: degree,
        channels,
        ..Default::default()
    };
    let k = g.sh_coeffs();
    for i in 0..n {
        let f = i as f32;
        g.means.push([f, 0.0, 0.0]);
        g.quats.push([1.0, f, 0.0, 0.0]);
        g.log_scales.push([f; 3]);
        g.opacity_logits.push(f);
        g.sh.extend((0..k).map(|j| [f, j as f32, 0.0]));
        g.features
            .extend((0..channels).map(|c| f * 10.0 + c as f32));
    }
    g
}

#[test]
fn compact_keeps_every_array_consistent() {
    let mut g = sample_map(6, 2, 3);
    let keep = [true, false, true, false, false, true];
    compact(&mut g, &keep).unwrap();
    assert!(g.validate().is_ok());
    assert_eq!(g.len(), 3);
    let kept: Vec<f32> = g.means.iter().map(|m| m[0]).collect();
    assert_eq!(kept, vec![0.0, 2.0, 5.0]);
    assert_eq!(g.opacity_logits, vec![0.0, 2.0, 5.0]);
    // SH block of the second survivor is Gaussian 2's, all 9 coefficients in order.
    let block: Vec<[f32; 3]> = g.sh[9..18].to_vec();
    assert_eq!(
        block,
        (0..9).map(|j| [2.0, j as f32, 0.0]).collect::<Vec<_>>()
    );
    assert_eq!(&g.features[3..6], &[20.0, 21.0, 22.0]);

    // A wrong-length mask is an error and changes nothing.
    let before = g.clone();
    assert!(compact(&mut g, &[true]).is_err());
    assert_eq!(g, before);
    compact(&mut g, &[false; 3]).unwrap();
    assert!(g.is_empty() && g.validate().is_ok());
}

#[test]
fn back_project_appends_to_a_map_with_higher_sh_and_features() {
    let (img, d, k, p) = (rgb(), wall(1.0), intr(), pose());
    let mut g = sample_map(2, 3, 4);
    let n = back_project(
        &input(&img, &d, &k, &p, None),
        &cfg(8, Sampling::Stride),
        0,
        &mut g,
    )
    .unwrap();
    assert_eq!(g.len(), 2 + n);
    assert!(g.validate().is_ok());
    assert!(g.features[8..].iter().all(|&x| x == 0.0));
}
