//! Numbers in a URDF checked before urdf-rs reads it: urdf-rs turns an unparsable number into 0
//! without a word, so a typo would load as a different robot.

use super::RobotError;
use std::path::Path;

/// Numeric attributes of URDF elements that must hold finite numbers.
const NUMERIC_ATTRIBUTES: &[&str] = &[
    "xyz", "rpy", "size", "radius", "length", "value", "lower", "upper", "effort", "velocity", "ixx", "ixy", "ixz",
    "iyy", "iyz", "izz", "damping", "friction", "scale",
];

/// Checks every numeric attribute before urdf-rs sees the text, so that an error can name the
/// line, the element and the bad value (urdf-rs would say only "expected 3 found 2"), and so that
/// NaN and infinities — which Rust's float parser accepts — are refused.
pub(super) fn check_numeric_attributes(text: &str, file: &Path) -> Result<(), RobotError> {
    let text = blank_comments(text);
    let mut owner = String::new();
    for (line_index, line) in text.lines().enumerate() {
        for tag in ["<link", "<joint"] {
            if let Some(pos) = line.find(tag) {
                let rest = &line[pos + tag.len()..];
                if rest.starts_with(char::is_whitespace) {
                    if let Some(name) = attribute_value(rest, "name") {
                        owner = format!("{} '{}'", &tag[1..], name);
                    }
                }
            }
        }
        for attribute in NUMERIC_ATTRIBUTES {
            let mut search = line;
            while let Some(value) = attribute_value(search, attribute) {
                let bad = value.split_whitespace().find(|w| !w.parse::<f64>().is_ok_and(f64::is_finite));
                let element_tag = element_before(line, attribute).unwrap_or("element");
                if value.trim().is_empty() || bad.is_some() {
                    return Err(RobotError {
                        file: file.to_path_buf(),
                        element: if owner.is_empty() {
                            format!("<{element_tag}>")
                        } else {
                            format!("{owner} <{element_tag}>")
                        },
                        problem: format!(
                            "line {}: attribute {attribute}=\"{value}\" must be finite numbers ('{}' is not)",
                            line_index + 1,
                            bad.unwrap_or("")
                        ),
                    });
                }
                // Continue after this occurrence.
                let key = format!("{attribute}=\"{value}\"");
                match search.find(&key) {
                    Some(p) => search = &search[p + key.len()..],
                    None => break,
                }
            }
        }
    }
    Ok(())
}

/// `text` with every XML comment (`<!-- … -->`, over lines or not) blanked out, line breaks
/// kept so that line numbers stay: what a comment holds (a commented-out xacro property, say)
/// is not part of the robot. An unclosed comment runs to the end; urdf-rs then refuses the file.
fn blank_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("<!--") {
        out.push_str(&rest[..start]);
        let body = &rest[start..];
        let end = body[4..].find("-->").map_or(body.len(), |e| e + 4 + 3);
        out.extend(body[..end].chars().map(|c| if c == '\n' { '\n' } else { ' ' }));
        rest = &body[end..];
    }
    out.push_str(rest);
    out
}

/// The value of `name="..."` in `text`, where `name` stands as a whole attribute name.
fn attribute_value<'a>(text: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let mut offset = 0;
    while let Some(found) = text[offset..].find(&key) {
        let start = offset + found;
        let preceded_by_space = start == 0 || text[..start].ends_with(char::is_whitespace);
        let value_start = start + key.len();
        if preceded_by_space {
            let end = text[value_start..].find('"')? + value_start;
            return Some(&text[value_start..end]);
        }
        offset = value_start;
    }
    None
}

/// The tag name of the element in which `attribute` stands on `line`.
fn element_before<'a>(line: &'a str, attribute: &str) -> Option<&'a str> {
    let at = line.find(&format!("{attribute}=\""))?;
    let open = line[..at].rfind('<')?;
    line[open + 1..at].split_whitespace().next()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attribute_scanner_finds_values() {
        assert_eq!(attribute_value(r#"<origin xyz="1 2 3" rpy="0 0 0"/>"#, "xyz"), Some("1 2 3"));
        assert_eq!(attribute_value(r#"<origin rpy="0 0 0"/>"#, "xyz"), None);
        assert_eq!(element_before(r#"  <origin xyz="1 2 3"/>"#, "xyz"), Some("origin"));
    }

    #[test]
    fn numbers_in_comments_are_not_checked_and_line_numbers_stay() {
        let file = Path::new("robot.urdf");
        // Unitree-style and Bolt-style commented-out xacro, on one line and over three.
        let commented = "<robot>\n  <!-- <origin xyz=\"${x} 0 0\"/> -->\n  <!--xacro:property name=\"a\" value=\"${2 * 0.001}\" />\n  <xacro:property name=\"b\" value=\"${c}\" /-->\n  <link name=\"base\"><inertial><mass value=\"1.5\"/></inertial></link>\n</robot>\n";
        assert!(check_numeric_attributes(commented, file).is_ok());
        // A bad number after a comment on the same line, and one after a multi-line comment.
        let after = "<robot>\n  <!-- x --> <origin xyz=\"1 nan 0\"/>\n</robot>\n";
        let err = check_numeric_attributes(after, file).unwrap_err();
        assert!(err.problem.starts_with("line 2: attribute xyz=\"1 nan 0\""), "{}", err.problem);
        let below = "<robot>\n<!--\n\n-->\n<link name=\"base\">\n<origin rpy=\"0 0 ${yaw}\"/>\n</link>\n</robot>\n";
        let err = check_numeric_attributes(below, file).unwrap_err();
        assert!(err.problem.starts_with("line 6: attribute rpy="), "{}", err.problem);
        assert_eq!(err.element, "link 'base' <origin>");
        // A comment that never closes hides the rest from this check (the XML parser refuses it).
        assert!(check_numeric_attributes("<robot>\n<!-- <origin xyz=\"a\"/>\n", file).is_ok());
    }
}
