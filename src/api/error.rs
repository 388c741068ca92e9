//! RFC 9457 problem details: the one error envelope of every operation.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;
use utoipa::{IntoResponses, ToSchema};

/// At most this many element errors are listed in one problem (the first ones found).
pub const MAX_REPORTED_ERRORS: usize = 20;

/// One invalid element of the request.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct FieldError {
    /// JSON Pointer (RFC 6901) into the request body, e.g. `/a/quaternions/17`.
    #[schema(example = "/a/quaternions/17")]
    pub pointer: String,
    /// What is wrong with it.
    #[schema(example = "zero-length quaternion")]
    pub message: String,
}

/// An RFC 9457 problem (`application/problem+json`).
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
pub struct Problem {
    /// A URI naming the kind of problem.
    #[serde(rename = "type")]
    #[schema(example = "urn:rotation-service:problem:invalid-request")]
    pub kind: String,
    /// A short summary of the kind of problem.
    #[schema(example = "Invalid request")]
    pub title: String,
    /// The HTTP status code.
    #[schema(example = 422)]
    pub status: u16,
    /// What went wrong in this request.
    pub detail: String,
    /// The offending elements, each with a JSON Pointer into the request.
    pub errors: Vec<FieldError>,
}

/// An error answered with a problem body.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// The status.
    pub status: StatusCode,
    /// The problem body (boxed: errors travel through every `Result` of the request path).
    pub problem: Box<Problem>,
    /// Seconds for a `Retry-After` header (503 when shedding load).
    pub retry_after: Option<u64>,
}

impl ApiError {
    fn new(status: StatusCode, slug: &str, title: &str, detail: impl Into<String>) -> Self {
        Self {
            status,
            problem: Box::new(Problem {
                kind: format!("urn:rotation-service:problem:{slug}"),
                title: title.to_owned(),
                status: status.as_u16(),
                detail: detail.into(),
                errors: Vec::new(),
            }),
            retry_after: None,
        }
    }

    /// 400: the body is not well-formed JSON.
    pub fn malformed(detail: impl Into<String>, pointer: Option<String>) -> Self {
        let detail = detail.into();
        let mut e = Self::new(
            StatusCode::BAD_REQUEST,
            "malformed-json",
            "Malformed JSON",
            detail.clone(),
        );
        if let Some(pointer) = pointer {
            e.problem.errors.push(FieldError {
                pointer,
                message: detail,
            });
        }
        e
    }

    /// 400: the body is not well-formed `multipart/form-data` (no boundary, a broken part, no
    /// closing boundary).
    pub fn malformed_multipart(detail: impl Into<String>) -> Self {
        Self::new(
            StatusCode::BAD_REQUEST,
            "malformed-multipart",
            "Malformed multipart body",
            detail.into(),
        )
    }

    /// 413: the body is larger than the configured limit.
    pub fn too_large(limit: usize) -> Self {
        Self::new(
            StatusCode::PAYLOAD_TOO_LARGE,
            "body-too-large",
            "Request body too large",
            format!("the request body exceeds the limit of {limit} bytes"),
        )
    }

    /// 415: the body is not declared as JSON.
    pub fn unsupported_media_type(got: Option<&str>) -> Self {
        Self::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-media-type",
            "Unsupported media type",
            match got {
                Some(t) => format!("expected Content-Type: application/json, got {t:?}"),
                None => "expected Content-Type: application/json, got none".to_owned(),
            },
        )
    }

    /// 415: the body is in a content coding the service does not read.
    pub fn unsupported_encoding(coding: &str) -> Self {
        Self::new(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "unsupported-content-encoding",
            "Unsupported content encoding",
            format!(
                "the request body's Content-Encoding {coding:?} is not supported: send it as \
                 gzip, zstd or uncompressed"
            ),
        )
    }

    /// 422 with one element error.
    pub fn invalid(pointer: impl Into<String>, message: impl Into<String>) -> Self {
        Self::invalid_many(vec![FieldError {
            pointer: pointer.into(),
            message: message.into(),
        }])
    }

    /// 422 with several element errors (at least one).
    pub fn invalid_many(errors: Vec<FieldError>) -> Self {
        let detail = match errors.as_slice() {
            [one] => format!("{}: {}", one.pointer, one.message),
            [first, ..] => format!(
                "{} invalid elements; the first is {}: {}",
                errors.len(),
                first.pointer,
                first.message
            ),
            [] => "the request is invalid".to_owned(),
        };
        let mut e = Self::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid-request",
            "Invalid request",
            detail,
        );
        e.problem.errors = errors;
        e
    }

    /// 503 while shedding load or timing out; the client may retry after `seconds`.
    pub fn unavailable(detail: impl Into<String>, seconds: u64) -> Self {
        let mut e = Self::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "unavailable",
            "Service unavailable",
            detail,
        );
        e.retry_after = Some(seconds);
        e
    }

    /// 408: the body did not arrive within the body-read timeout.
    pub fn request_timeout(limit: std::time::Duration) -> Self {
        Self::new(
            StatusCode::REQUEST_TIMEOUT,
            "request-timeout",
            "Request timeout",
            format!(
                "the request body did not arrive within {} s",
                limit.as_secs_f64()
            ),
        )
    }

    /// 413 or 503 for a request the memory budget cannot hold: 413 when it alone needs more
    /// than the whole budget, 503 with `Retry-After` when there was no room within the wait.
    pub fn over_budget(e: &crate::api::budget::BudgetError) -> Self {
        use crate::api::budget::BudgetError;
        match *e {
            BudgetError::TooLarge { needed, budget } => Self::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "memory-budget-exceeded",
                "Request too large for the memory budget",
                format!(
                    "the request needs about {needed} bytes of memory, more than the whole \
                     memory budget of {budget} bytes: send it in smaller parts"
                ),
            ),
            BudgetError::Busy { needed, budget } => {
                let mut e = Self::new(
                    StatusCode::SERVICE_UNAVAILABLE,
                    "memory-budget-busy",
                    "Memory budget busy",
                    format!(
                        "the request needs about {needed} bytes of memory and the memory budget \
                         of {budget} bytes is held by requests in flight: retry later"
                    ),
                );
                e.retry_after = Some(crate::api::ops::RETRY_AFTER_SECS);
                e
            }
        }
    }

    /// 500: a failure of the service itself (never expected).
    pub fn internal() -> Self {
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "Internal error",
            "the request could not be completed",
        )
    }

    /// 401: a `/v1` route needs a valid bearer key.
    pub fn unauthorized() -> Self {
        Self::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "Unauthorized",
            "this route needs the header Authorization: Bearer <key> with a valid API key",
        )
    }

    /// 404 for an unknown route.
    pub fn not_found(path: &str) -> Self {
        Self::new(
            StatusCode::NOT_FOUND,
            "not-found",
            "Not found",
            format!("no route {path}"),
        )
    }

    /// 405 for a known route with the wrong method.
    pub fn method_not_allowed() -> Self {
        Self::new(
            StatusCode::METHOD_NOT_ALLOWED,
            "method-not-allowed",
            "Method not allowed",
            "this route does not accept that method",
        )
    }

    /// 406: the client accepts none of the representations the route can produce.
    pub fn not_acceptable(offered: &str) -> Self {
        Self::new(
            StatusCode::NOT_ACCEPTABLE,
            "not-acceptable",
            "Not acceptable",
            format!("this route can answer with {offered}"),
        )
    }

    /// The problem as an `{"error": ...}` entry of a batch result.
    pub fn into_problem(self) -> Problem {
        *self.problem
    }
}

/// Escapes one reference token of a JSON Pointer (RFC 6901 §4).
pub fn escape_token(token: &str) -> String {
    token.replace('~', "~0").replace('/', "~1")
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = serde_json::to_vec(&self.problem).unwrap_or_default();
        let mut resp = (self.status, body).into_response();
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if let Some(s) = self.retry_after {
            resp.headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(s));
        }
        resp
    }
}

/// The error statuses every JSON operation can answer with.
#[allow(dead_code)] // only its derived OpenAPI description is used
#[derive(IntoResponses)]
pub enum ErrorResponses {
    /// The body is not well-formed JSON.
    #[response(status = 400, content_type = "application/problem+json")]
    BadRequest(Problem),
    /// A valid API key is required (only when the service is configured with keys).
    #[response(status = 401, content_type = "application/problem+json")]
    Unauthorized(Problem),
    /// The body exceeds the configured size limit.
    #[response(status = 413, content_type = "application/problem+json")]
    PayloadTooLarge(Problem),
    /// The body is not declared as `application/json`.
    #[response(status = 415, content_type = "application/problem+json")]
    UnsupportedMediaType(Problem),
    /// Well-formed but invalid: the `errors` pointers name the offending elements.
    #[response(status = 422, content_type = "application/problem+json")]
    Unprocessable(Problem),
    /// Shedding load or past the request timeout; retry after the `Retry-After` seconds.
    #[response(status = 503, content_type = "application/problem+json")]
    Unavailable(Problem),
}
