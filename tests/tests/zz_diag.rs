use opencv::core::{Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;
use opencv::{calib3d, imgcodecs, imgproc};
use padtrack_tests::run_padtrack;

#[test]
fn diag() {
    let dir = std::path::Path::new("/tmp/diag");
    let _ = std::fs::remove_dir_all(dir);
    let out = run_padtrack(["render-chessboards", "--out", "/tmp/diag", "--camera-info", "/tmp/truth.yaml", "--views", "16", "--truth-corners", "/tmp/diag-truth.json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let truth: serde_json::Value = serde_json::from_str(&std::fs::read_to_string("/tmp/diag-truth.json").unwrap()).unwrap();
    for win in [3, 5, 7, 11] {
    for i in 0..16 {
        let name = format!("view_{i:02}.png");
        let img = imgcodecs::imread(dir.join(&name).to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
        let mut corners = Vector::<Point2f>::new();
        let ok = calib3d::find_chessboard_corners(&img, Size::new(9, 6), &mut corners, calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_NORMALIZE_IMAGE).unwrap();
        if !ok { eprintln!("{name}: none"); continue; }
        let c = TermCriteria::new(TermCriteria_Type::COUNT as i32 | TermCriteria_Type::EPS as i32, 100, 1e-4).unwrap();
        imgproc::corner_sub_pix(&img, &mut corners, Size::new(win, win), Size::new(-1, -1), c).unwrap();
        let t = truth[&name].as_array().unwrap();
        // handle reversed order
        let n = t.len();
        let err = |rev: bool| -> (f64, f64, f64, f64) {
            let mut s = 0.0; let mut m: f64 = 0.0; let mut mx = 0.0; let mut my = 0.0;
            for k in 0..n {
                let p = corners.get(if rev { n - 1 - k } else { k }).unwrap();
                let (tu, tv) = (t[k][0].as_f64().unwrap(), t[k][1].as_f64().unwrap());
                let d = (f64::from(p.x) - tu).hypot(f64::from(p.y) - tv);
                mx += f64::from(p.x) - tu; my += f64::from(p.y) - tv;
                s += d * d; m = m.max(d);
            }
            ((s / n as f64).sqrt(), m, mx / n as f64, my / n as f64)
        };
        let (a, b) = (err(false), err(true));
        let e = if a.0 < b.0 { a } else { b };
        eprintln!("win {win} {name}: rms {:.4} max {:.4} mean ({:.4}, {:.4})", e.0, e.1, e.2, e.3);
    }
    }
}
