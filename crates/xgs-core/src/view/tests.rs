//! The viewer's chunks decode to the map within their quantisation steps, subsampling keeps
//! the heaviest Gaussians, and the page text embeds what the script needs.

use std::path::Path;

use super::*;

fn map(n: usize) -> Gaussians {
    let mut g = Gaussians::default();
    for i in 0..n {
        let t = i as f32 / n as f32;
        g.means.push([t * 4.0 - 2.0, (t * 7.0).sin(), 1.0 + t]);
        g.quats.push([-(0.5 + t), 0.2, -0.3 * t, 0.1]);
        g.log_scales.push([-4.0 + t, -3.0, -5.0 + 2.0 * t]);
        g.opacity_logits.push(4.0 * t - 2.0);
        g.sh.push([(t - 0.5) / SH_C0, 0.1, -0.2]);
    }
    g.channels = 3;
    g.features = (0..n * 3).map(|k| ((k * 7) % 5) as f32).collect();
    g
}

#[test]
fn chunks_round_trip_within_their_steps() {
    let g = map(100);
    let idx: Vec<usize> = (0..100).collect();
    let rel: Vec<f32> = (0..100).map(|i| i as f32 / 99.0).collect();
    let c = encode_chunk(&g, &idx, Some(&rel));
    assert_eq!(c.len(), HEADER_BYTES + 100 * bytes_per_gaussian(true, true));
    let d = decode_chunk(&c, Path::new("chunk")).unwrap();
    for (i, x) in d.iter().enumerate() {
        for a in 0..3 {
            assert!(
                (x.mean[a] - g.means[i][a]).abs() < 4.0 / 65535.0 + 1e-5,
                "{i}"
            );
            assert!(
                (x.log_scale[a] - g.log_scales[i][a]).abs() <= 3.0 / 255.0,
                "{i}"
            );
        }
        let q = g.quats[i];
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        // The stored quaternion is ±q / |q|: compare up to sign.
        let dot: f32 = (0..4).map(|a| x.quat[a] * q[a] / n).sum();
        assert!(dot.abs() > 0.999, "{i}: {dot}");
        assert!((x.opacity - sigmoid(g.opacity_logits[i])).abs() <= 0.5 / 255.0 + 1e-6);
        assert!((x.rgb[0] - (SH_C0 * g.sh[i][0] + 0.5)).abs() <= 0.5 / 255.0 + 1e-6);
        assert_eq!(x.code, top_code(&g, i));
        assert!((x.relevance - rel[i]).abs() <= 0.5 / 255.0 + 1e-6);
    }
    assert!(decode_chunk(&c[..c.len() - 1], Path::new("chunk")).is_err());
    assert!(decode_chunk(b"nope", Path::new("chunk")).is_err());
}

#[test]
fn subsampling_keeps_the_heaviest_and_drops_the_undrawable() {
    let mut g = map(10);
    g.opacity_logits[3] = -20.0; // below 1/255: the rasterizer culls it
    g.means[4][0] = f32::NAN;
    let all = subsample(&g, usize::MAX);
    assert_eq!(all, vec![0, 1, 2, 5, 6, 7, 8, 9]);
    let three = subsample(&g, 3);
    // Opacity and size both grow with the index in `map`.
    assert_eq!(three, vec![7, 8, 9]);
    let scene = build_scene(
        &MapData {
            gaussians: g,
            semantic: None,
        },
        SceneParts {
            max_gaussians: 3,
            ..SceneParts::default()
        },
    );
    assert_eq!((scene.meta.gaussians, scene.meta.total), (3, 10));
    assert!(
        scene.meta.notes[0].contains("subsampled"),
        "{:?}",
        scene.meta.notes
    );
}

#[test]
fn base64_matches_rfc_4648() {
    assert_eq!(base64(b""), "");
    assert_eq!(base64(b"f"), "Zg==");
    assert_eq!(base64(b"fo"), "Zm8=");
    assert_eq!(base64(b"foobar"), "Zm9vYmFy");
    assert_eq!(base64(&[0xff, 0xfe, 0xfd]), "//79");
}

#[test]
fn embedded_page_carries_meta_chunks_and_script() {
    let g = map(5);
    let mut scene = build_scene(
        &MapData {
            gaussians: g,
            semantic: None,
        },
        SceneParts {
            title: "</script><b>".into(),
            max_gaussians: usize::MAX,
            ..SceneParts::default()
        },
    );
    scene.meta.notes.push("a </script> in a note".into());
    let h = embedded_viewer_html(&scene);
    assert_eq!(h.matches("</script>").count(), 4, "{h}");
    assert!(h.contains("XGSViewer.embedded"));
    assert!(h.contains(&base64(&scene.chunks[0])));
    assert!(server_page_html("a<b").contains("xgs view: a&lt;b"));
}

/// The viewer's scripts, in the order `VIEWER_JS` joins them.
const VIEWER_PARTS: [(&str, &str); 4] = [
    ("scene.js", include_str!("viewer/scene.js")),
    ("camera.js", include_str!("viewer/camera.js")),
    ("render.js", include_str!("viewer/render.js")),
    ("ui.js", include_str!("viewer/ui.js")),
];

#[test]
fn the_viewer_script_is_every_part_in_order() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/view/viewer");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".js"))
        .collect();
    files.sort();
    let mut names: Vec<String> = VIEWER_PARTS.iter().map(|(n, _)| n.to_string()).collect();
    names.sort();
    assert_eq!(
        files, names,
        "a script in view/viewer/ that VIEWER_JS leaves out"
    );
    let mut at = 0;
    for (name, text) in VIEWER_PARTS {
        assert!(
            text.trim_start().starts_with("/*"),
            "{name} opens with its job"
        );
        assert!(text.lines().count() > 20, "{name} is nearly empty");
        let found = VIEWER_JS[at..].find(text);
        at += found.unwrap_or_else(|| panic!("VIEWER_JS lacks {name}, or has it out of order"));
        at += text.len();
    }
    assert!(VIEWER_JS.starts_with("var XGSViewer = (function () {\n'use strict';"));
    assert!(VIEWER_JS[at..].contains("return { embedded: embedded, served: served"));
}
