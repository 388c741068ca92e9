//! Content negotiation (RFC 9110 §12.5.1): which of the representations an operation offers the
//! request's `Accept` header rates highest.

use super::super::error::ApiError;
use axum::http::{HeaderMap, header};

/// A representation of an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `application/json`.
    Json,
    /// `image/svg+xml`: a plot of the answer.
    Svg,
    /// `application/x-npz`: the numeric arrays of the answer as `<f8` NPY members named by
    /// their JSON place, the rest in `response.json` (api.md "Binary arrays").
    Npz,
}

impl Format {
    /// The media type.
    pub fn media_type(self) -> &'static str {
        match self {
            Format::Json => "application/json",
            Format::Svg => "image/svg+xml",
            Format::Npz => "application/x-npz",
        }
    }
}

/// The entry of `offered` (in the server's order of preference) that the request's `Accept`
/// header rates highest. Each offer gets the quality of the most specific range matching it
/// (`type/subtype` over `type/*` over `*/*`; parameters other than `q` are ignored); ties go to
/// the earlier offer. No (readable) `Accept` header accepts anything: the first offer.
///
/// # Errors
/// 406 when every offer has quality 0 (none matches, or `q=0`).
pub fn negotiate(headers: &HeaderMap, offered: &[Format]) -> Result<Format, ApiError> {
    let ranges: Vec<(String, f64)> = headers
        .get_all(header::ACCEPT)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .filter_map(media_range)
        .collect();
    let refuse = || {
        let names: Vec<&str> = offered.iter().map(|f| f.media_type()).collect();
        ApiError::not_acceptable(&names.join(" or "))
    };
    if ranges.is_empty() {
        return offered.first().copied().ok_or_else(refuse);
    }
    let quality = |offer: &str| -> f64 {
        let kind = offer.split('/').next().unwrap_or("");
        let mut best: Option<(u8, f64)> = None;
        for (range, q) in &ranges {
            let specificity = if range == offer {
                3
            } else if range.strip_suffix("/*") == Some(kind) {
                2
            } else if range == "*/*" {
                1
            } else {
                continue;
            };
            if best.is_none_or(|(s, _)| specificity > s) {
                best = Some((specificity, *q));
            }
        }
        best.map_or(0.0, |(_, q)| q)
    };
    let mut chosen: Option<(Format, f64)> = None;
    for &offer in offered {
        let q = quality(offer.media_type());
        if q > 0.0 && chosen.is_none_or(|(_, best)| q > best) {
            chosen = Some((offer, q));
        }
    }
    chosen.map(|(offer, _)| offer).ok_or_else(refuse)
}

/// One element of an `Accept` header: the lower-cased media range and its quality, `None` when
/// it is empty or its `q` is not a number in [0, 1].
fn media_range(element: &str) -> Option<(String, f64)> {
    let mut parts = element.split(';');
    let range = parts.next()?.trim().to_ascii_lowercase();
    if range.is_empty() {
        return None;
    }
    let mut q = 1.0;
    for param in parts {
        if let Some((name, value)) = param.split_once('=')
            && name.trim().eq_ignore_ascii_case("q")
        {
            q = value
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|q| (0.0..=1.0).contains(q))?;
        }
    }
    Some((range, q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{HeaderValue, StatusCode};

    fn accept(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(value).unwrap());
        h
    }

    const OFFERED: [Format; 2] = [Format::Json, Format::Svg];

    #[test]
    fn negotiation_takes_the_most_specific_range_and_breaks_ties_by_the_servers_order() {
        let pick = |a: &str| negotiate(&accept(a), &OFFERED).map_err(|e| e.status);
        assert_eq!(negotiate(&HeaderMap::new(), &OFFERED), Ok(Format::Json));
        assert_eq!(pick("*/*"), Ok(Format::Json));
        assert_eq!(pick("IMAGE/SVG+XML"), Ok(Format::Svg));
        assert_eq!(pick("image/svg+xml, application/json"), Ok(Format::Json));
        assert_eq!(
            pick("application/json; q=0.4, image/*; q=0.5"),
            Ok(Format::Svg)
        );
        assert_eq!(pick("*/*;q=0.1, image/svg+xml"), Ok(Format::Svg));
        assert_eq!(pick("application/json;q=0, */*"), Ok(Format::Svg));
        assert_eq!(
            pick("text/html, application/json;charset=utf-8"),
            Ok(Format::Json)
        );
        // A range with an unreadable q is ignored.
        assert_eq!(
            pick("image/svg+xml;q=high, application/json;q=0.2"),
            Ok(Format::Json)
        );
        for refused in [
            "text/html",
            "application/json;q=0, image/svg+xml;q=0",
            "image/png",
        ] {
            assert_eq!(pick(refused), Err(StatusCode::NOT_ACCEPTABLE), "{refused}");
        }
        let e = negotiate(&accept("text/html"), &OFFERED).unwrap_err();
        assert_eq!(
            e.problem.detail,
            "this route can answer with application/json or image/svg+xml"
        );
    }
}
