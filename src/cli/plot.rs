//! A small SVG writer for log–log error-versus-time plots (no fonts or libraries needed).

use std::fmt::Write;

/// One curve: a label, its points (x, y > 0) and whether to draw it dashed.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
    pub colour: &'static str,
}

pub const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
];

fn decades(lo: f64, hi: f64) -> (f64, f64) {
    (
        lo.log10().floor(),
        hi.log10().ceil().max(lo.log10().floor() + 1.0),
    )
}

/// An SVG document plotting `series` with logarithmic axes.
pub fn log_log_svg(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> String {
    let (w, h) = (720.0, 480.0);
    let (left, right, top, bottom) = (80.0, 180.0, 40.0, 60.0);
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        // Log axes: a first merge before any phase logs an infinite estimated error.
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (1.0, 10.0, 0.01, 1.0);
    }
    let (dx0, dx1) = decades(x0, x1);
    let (dy0, dy1) = decades(y0, y1);
    let px = |x: f64| left + (x.log10() - dx0) / (dx1 - dx0) * (w - left - right);
    let py = |y: f64| top + (dy1 - y.log10()) / (dy1 - dy0) * (h - top - bottom);
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">{}</text>"#,
        (left + w - right) / 2.0,
        escape(title)
    );
    // Grid and tick labels at 1, 2, 5 per decade.
    for d in dx0 as i32..=dx1 as i32 {
        for m in [1.0, 2.0, 5.0] {
            let x = m * 10f64.powi(d);
            if x.log10() > dx1 + 1e-9 {
                continue;
            }
            let gx = px(x);
            let _ = writeln!(
                svg,
                r##"<line x1="{gx:.1}" y1="{top}" x2="{gx:.1}" y2="{}" stroke="{}" stroke-width="1"/>"##,
                h - bottom,
                if m == 1.0 { "#bbb" } else { "#eee" }
            );
            let _ = writeln!(
                svg,
                r#"<text x="{gx:.1}" y="{}" text-anchor="middle">{}</text>"#,
                h - bottom + 16.0,
                trim(x)
            );
        }
    }
    for d in dy0 as i32..=dy1 as i32 {
        for m in [1.0, 2.0, 5.0] {
            let y = m * 10f64.powi(d);
            if y.log10() > dy1 + 1e-9 {
                continue;
            }
            let gy = py(y);
            let _ = writeln!(
                svg,
                r##"<line x1="{left}" y1="{gy:.1}" x2="{}" y2="{gy:.1}" stroke="{}" stroke-width="1"/>"##,
                w - right,
                if m == 1.0 { "#bbb" } else { "#eee" }
            );
            let _ = writeln!(
                svg,
                r#"<text x="{}" y="{:.1}" text-anchor="end">{}%</text>"#,
                left - 6.0,
                gy + 4.0,
                trim(100.0 * y)
            );
        }
    }
    let _ = writeln!(
        svg,
        r#"<rect x="{left}" y="{top}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - left - right,
        h - top - bottom
    );
    let _ = writeln!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        (left + w - right) / 2.0,
        h - 18.0,
        escape(x_label)
    );
    let _ = writeln!(
        svg,
        r#"<text transform="translate(20 {}) rotate(-90)" text-anchor="middle">{}</text>"#,
        (top + h - bottom) / 2.0,
        escape(y_label)
    );
    for (i, s) in series.iter().enumerate() {
        let path: Vec<String> = s
            .points
            .iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
            .map(|&(x, y)| format!("{:.1},{:.1}", px(x), py(y)))
            .collect();
        if path.is_empty() {
            continue;
        }
        let dash = if s.dashed {
            r#" stroke-dasharray="6 4""#
        } else {
            ""
        };
        let _ = writeln!(
            svg,
            r#"<polyline fill="none" stroke="{}" stroke-width="2"{dash} points="{}"/>"#,
            s.colour,
            path.join(" ")
        );
        let ly = top + 16.0 + 20.0 * i as f64;
        let lx = w - right + 12.0;
        let _ = writeln!(
            svg,
            r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{}" stroke-width="2"{dash}/>"#,
            lx + 24.0,
            s.colour
        );
        let _ = writeln!(
            svg,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 30.0,
            ly + 4.0,
            escape(&s.label)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

fn trim(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn infinite_errors_are_left_out_of_the_axes() {
        // A convergence log's first merge, before any phase, has an infinite estimated error;
        // it once made the tick loop run to i32::MAX decades (and memory without bound).
        let series = [Series {
            label: "estimated".into(),
            points: vec![(1.0, f64::INFINITY), (2.0, 0.5), (100.0, 0.05)],
            dashed: true,
            colour: COLOURS[0],
        }];
        let svg = log_log_svg("t", "seconds", "error", &series);
        assert!(svg.len() < 100_000, "{} bytes", svg.len());
        assert!(!svg.contains("inf") && !svg.contains("NaN"));
    }
}
