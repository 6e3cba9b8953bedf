//! A TOML syntax or type error as one line: where it is (line, column, the line's text) and what
//! toml found wrong (which names the unknown or missing key, or the type it expected).

/// `e`, an error in `text`, described at its place in `text`.
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    describe_toml_error_in(text, e, None)
}

/// `e`, an error in `text`, described at its place in `written` if `text` was merged from it (a
/// config file over the derived defaults): the line of `written` with the same text. A line
/// `written` does not have is quoted without a place.
pub fn describe_toml_error_in(text: &str, e: &toml::de::Error, written: Option<&str>) -> String {
    let message = e.message().trim_end().replace('\n', " ");
    let Some(span) = e.span() else { return message };
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |p| p + 1);
    let line = text[line_start..].lines().next().unwrap_or("");
    let indent = |l: &str| l.len() - l.trim_start().len();
    let (mut line_number, mut column) = (text[..start].matches('\n').count() + 1, start - line_start + 1);
    if let Some(written) = written {
        let Some((k, there)) = written.lines().enumerate().find(|(_, l)| l.trim() == line.trim()) else {
            return format!("{message} (at `{}`)", line.trim());
        };
        line_number = k + 1;
        column = (column + indent(there)).saturating_sub(indent(line)).max(1);
    }
    format!("line {line_number}, column {column}: {message} (at `{}`)", line.trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Gait {
        gait: Period,
    }
    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Period {
        period_s: f64,
    }

    #[test]
    fn an_error_in_a_merged_document_is_placed_in_the_written_file() {
        let merged = "# defaults\n\n[gait]\nstep = 1\n  period_s = \"fast\"\n";
        let e = toml::from_str::<Gait>(merged).unwrap_err();
        let plain = describe_toml_error(merged, &e);
        assert!(plain.starts_with("line 5, column 14: invalid type: string \"fast\", expected f64"), "{plain}");
        let written = "[gait]\nperiod_s = \"fast\"\n";
        let placed = describe_toml_error_in(merged, &e, Some(written));
        assert!(placed.starts_with("line 2, column 12: invalid type"), "{placed}");
        assert!(placed.ends_with("(at `period_s = \"fast\"`)"), "{placed}");
        let elsewhere = describe_toml_error_in(merged, &e, Some("[gait]\n"));
        assert!(
            elsewhere.starts_with("invalid type") && elsewhere.ends_with("(at `period_s = \"fast\"`)"),
            "{elsewhere}"
        );
    }
}
