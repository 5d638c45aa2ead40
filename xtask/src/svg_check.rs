//! Checks on the text of the SVG figures (used by the tests): numeric labels are short and do
//! not overlap.

/// One `<text>` element: position, anchor, font size, content.
#[derive(Debug, Clone, PartialEq)]
pub struct Label {
    pub x: f64,
    pub y: f64,
    pub anchor: String,
    pub size: f64,
    pub rotated: bool,
    pub text: String,
}

fn attr(tag: &str, name: &str) -> Option<String> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let end = tag[start..].find('"')? + start;
    Some(tag[start..end].to_string())
}

/// Every `<text>` of an SVG document.
pub fn labels(svg: &str) -> Vec<Label> {
    let mut out = vec![];
    let mut rest = svg;
    while let Some(i) = rest.find("<text") {
        rest = &rest[i..];
        let Some(close) = rest.find('>') else { break };
        let tag = &rest[..close];
        let Some(end) = rest.find("</text>") else { break };
        let body = rest[close + 1..end].trim().to_string();
        out.push(Label {
            x: attr(tag, "x").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN),
            y: attr(tag, "y").and_then(|v| v.parse().ok()).unwrap_or(f64::NAN),
            anchor: attr(tag, "text-anchor").unwrap_or_else(|| "start".into()),
            size: attr(tag, "font-size").and_then(|v| v.parse().ok()).unwrap_or(0.0),
            rotated: tag.contains("rotate"),
            text: body,
        });
        rest = &rest[end + 7..];
    }
    out
}

/// Significant digits of a numeric label (`0.0123` → 3, `1.5e5` → 2), or None if not a number.
pub fn significant_digits(s: &str) -> Option<usize> {
    let s = s.trim();
    s.parse::<f64>().ok()?;
    let mantissa = s.split(['e', 'E']).next()?;
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    let trimmed = digits.trim_start_matches('0');
    let trimmed = if mantissa.contains('.') { trimmed } else { trimmed.trim_end_matches('0') };
    Some(trimmed.len().max(1))
}

/// The checks: every numeric label has at most 6 significant digits; labels of one horizontal
/// row (same y, centred) do not overlap (width estimated as characters × 0.64 × font size, the
/// DejaVu Sans digit width), and labels of one column (same x and anchor) are at least one font
/// size apart.
pub fn check_labels(svg: &str) -> Result<(), String> {
    let nums: Vec<Label> = labels(svg).into_iter().filter(|l| !l.rotated && significant_digits(&l.text).is_some()).collect();
    for l in &nums {
        let d = significant_digits(&l.text).unwrap_or(0);
        if d > 6 {
            return Err(format!("label `{}` has {d} significant digits", l.text));
        }
    }
    let w = |l: &Label| l.text.chars().count() as f64 * flexarm::plot::CHAR_EM * l.size;
    let mut rows: Vec<&Label> = nums.iter().filter(|l| l.anchor == "middle").collect();
    rows.sort_by(|a, b| a.y.total_cmp(&b.y).then(a.x.total_cmp(&b.x)));
    for p in rows.windows(2) {
        if p[0].y == p[1].y && p[1].x - 0.5 * w(p[1]) < p[0].x + 0.5 * w(p[0]) {
            return Err(format!("labels `{}` and `{}` overlap at y = {}", p[0].text, p[1].text, p[0].y));
        }
    }
    let mut cols: Vec<&Label> = nums.iter().filter(|l| l.anchor != "middle").collect();
    cols.sort_by(|a, b| a.anchor.cmp(&b.anchor).then(a.x.total_cmp(&b.x)).then(a.y.total_cmp(&b.y)));
    for p in cols.windows(2) {
        if p[0].x == p[1].x && p[0].anchor == p[1].anchor && (p[1].y - p[0].y) < p[0].size.max(p[1].size) {
            return Err(format!("labels `{}` and `{}` overlap at x = {}", p[0].text, p[1].text, p[0].x));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checks_catch_long_and_overlapping_labels() {
        let t = |x: f64, y: f64, a: &str, s: &str| format!("<text x=\"{x}\" y=\"{y}\" text-anchor=\"{a}\" font-size=\"13\">\n{s}\n</text>");
        assert_eq!(significant_digits("0.00030000000000000003"), Some(17));
        assert_eq!(significant_digits("1.5e5"), Some(2));
        assert_eq!(significant_digits("0.0123"), Some(3));
        assert_eq!(significant_digits("θ_d"), None);
        assert!(check_labels(&t(10.0, 5.0, "middle", "0.00030000000000000003")).is_err());
        assert!(check_labels(&format!("{}{}", t(10.0, 5.0, "middle", "0.25"), t(30.0, 5.0, "middle", "0.5"))).is_err());
        assert!(check_labels(&format!("{}{}", t(10.0, 5.0, "middle", "0.25"), t(60.0, 5.0, "middle", "0.5"))).is_ok());
        assert!(check_labels(&format!("{}{}", t(10.0, 5.0, "end", "1"), t(10.0, 12.0, "end", "2"))).is_err());
        assert!(check_labels(&format!("{}{}", t(10.0, 5.0, "end", "1"), t(10.0, 40.0, "end", "2"))).is_ok());
    }
}
