//! The request body: its declared media type, and its bytes read into one buffer under the body
//! limit.

use super::super::binary::align::Aligner;
use super::super::budget::{MemoryBudget, Reservation};
use super::super::error::ApiError;
use super::super::settings::Settings;
use axum::body::{Body, Bytes};
use axum::http::{HeaderMap, header};

/// The encodings a request body may come in.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BodyKind {
    /// `application/json` or any `application/*+json`.
    Json,
    /// `multipart/form-data` (NPY parts and files): the whole `Content-Type` value, whose
    /// `boundary` parameter delimits the parts.
    Multipart(String),
}

/// The kind of body the `Content-Type` header declares.
///
/// # Errors
/// 415 for any other media type, or none.
pub fn body_kind(headers: &HeaderMap) -> Result<BodyKind, ApiError> {
    let Some(value) = headers.get(header::CONTENT_TYPE) else {
        return Err(ApiError::unsupported_media_type(None));
    };
    let text = value.to_str().unwrap_or("");
    let essence = text
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
    {
        Ok(BodyKind::Json)
    } else if essence == "multipart/form-data" {
        Ok(BodyKind::Multipart(text.to_owned()))
    } else {
        Err(ApiError::unsupported_media_type(Some(text)))
    }
}

/// A body being read under the body limit and the memory budget.
#[derive(Debug)]
pub struct Reading {
    limit: usize,
    timeout: std::time::Duration,
    per_byte: f64,
    declared: Option<u64>,
    reservation: Reservation,
}

impl Reading {
    /// Checks the declared length against the body limit and reserves `per_byte` times it from
    /// the budget (at least one small reservation, which grows as the body does).
    ///
    /// # Errors
    /// 413 past the body limit or when the request alone exceeds the budget; 503 when the
    /// budget has no room within its wait.
    pub async fn start(
        headers: &HeaderMap,
        settings: &Settings,
        budget: &MemoryBudget,
        per_byte: f64,
    ) -> Result<Self, ApiError> {
        let limit = settings.body_limit;
        let declared = declared_length(headers);
        if declared.is_some_and(|n| n > limit as u64) {
            return Err(ApiError::too_large(limit));
        }
        let bytes = declared.map_or(0, |n| scaled(n as usize, per_byte));
        let reservation = budget
            .reserve(bytes.max(MIN_RESERVATION))
            .await
            .map_err(|e| ApiError::over_budget(&e))?;
        Ok(Self {
            limit,
            timeout: settings.body_read_timeout,
            per_byte,
            declared,
            reservation,
        })
    }

    /// Reads `body` into one contiguous buffer as it arrives, growing the reservation when the
    /// body outgrows it (no `Content-Length`, or a decompressed body).
    ///
    /// A declared body is copied frame by frame into one buffer of `Content-Length` bytes while
    /// the rest of it is still on the wire (a body of one frame, every small request, is kept as
    /// it came); a body of unknown length is kept as its frames and copied once into a buffer
    /// of their total when it ends (never more than the body limit before its 413).
    ///
    /// # Errors
    /// 413 past the body limit (counted as the bytes arrive), 408 when the whole body has not
    /// arrived within the body-read timeout, 400 when the connection fails, 503/413 when the
    /// budget cannot grow with the body.
    ///
    /// With an [`Aligner`] (a multipart body), every frame is copied into the buffer and the
    /// aligner pads each NPY header as it arrives, so that `f8` payloads lie at aligned
    /// addresses of the buffer.
    pub async fn read(&mut self, body: Body, aligner: Option<Aligner>) -> Result<Bytes, ApiError> {
        let timeout = self.timeout;
        match tokio::time::timeout(timeout, self.read_frames(body, aligner)).await {
            Ok(read) => read,
            Err(_) => Err(ApiError::request_timeout(timeout)),
        }
    }

    async fn read_frames(
        &mut self,
        mut body: Body,
        mut aligner: Option<Aligner>,
    ) -> Result<Bytes, ApiError> {
        use http_body_util::BodyExt;
        let limit = self.limit;
        let capacity = self
            .declared
            .map_or(0, |n| usize::try_from(n).unwrap_or(limit).min(limit))
            .saturating_add(if aligner.is_some() {
                Aligner::slack(ALIGNED_PARTS)
            } else {
                0
            });
        // Without a declared length (a chunked or a decompressed body) the frames are kept as
        // they come and copied once into a buffer of their total at the end: a growing buffer
        // would leave every smaller one it outgrew resident (the allocator keeps freed pages),
        // about twice the body limit for a gzip bomb before its 413.
        let mut frames: Vec<Bytes> = Vec::new();
        let mut buf: Vec<u8> = Vec::new();
        let mut received = 0usize;
        if self.declared.is_none() {
            aligner = None;
        }
        while let Some(frame) = body.frame().await {
            let frame = frame.map_err(|e| {
                ApiError::malformed(format!("could not read the request body: {e}"), None)
            })?;
            let Ok(data) = frame.into_data() else {
                continue; // trailers
            };
            received += data.len();
            if received > limit {
                return Err(ApiError::too_large(limit));
            }
            self.reservation
                .grow_to(scaled(received, self.per_byte))
                .await
                .map_err(|e| ApiError::over_budget(&e))?;
            if self.declared.is_none() || (aligner.is_none() && frames.is_empty() && buf.is_empty())
            {
                // The first frame of a declared body is kept as it came (a small body is one).
                frames.push(data);
                continue;
            }
            if buf.capacity() == 0 {
                buf.reserve_exact(capacity.max(received));
            }
            for head in frames.drain(..) {
                buf.extend_from_slice(&head);
            }
            buf.extend_from_slice(&data);
            if let Some(aligner) = aligner.as_mut() {
                aligner.advance(&mut buf);
            }
        }
        if buf.is_empty() && frames.len() == 1 {
            return Ok(frames.pop().unwrap_or_default());
        }
        if !frames.is_empty() {
            let total: usize = frames.iter().map(Bytes::len).sum();
            buf.reserve_exact(total);
            for f in frames.drain(..) {
                buf.extend_from_slice(&f);
            }
        }
        Ok(Bytes::from(buf))
    }

    /// The reservation, to be held until the answer has been sent.
    pub fn into_reservation(self) -> Reservation {
        self.reservation
    }
}

/// Reads and discards, in the background, the body of a request that was answered before its
/// body was read (406, 415, 413, 503): the client is usually still sending it, and closing the
/// connection under it would reset it before the client reads the answer (nginx's lingering
/// close does the same). Bounded by the body-read timeout and the body limit; nothing is kept.
pub fn drain_in_background(body: Body, settings: &Settings) {
    use http_body_util::BodyExt;
    let (limit, timeout) = (settings.body_limit, settings.body_read_timeout);
    tokio::spawn(async move {
        let mut body = body;
        let mut seen = 0usize;
        let drain = async {
            while let Some(Ok(frame)) = body.frame().await {
                if let Ok(data) = frame.into_data() {
                    seen = seen.saturating_add(data.len());
                    if seen > limit {
                        break;
                    }
                }
            }
        };
        let _ = tokio::time::timeout(timeout, drain).await;
    });
}

/// The NPY parts of a multipart body whose headers the buffer has room to pad (a body with more
/// has its payloads aligned by the parser).
const ALIGNED_PARTS: usize = 64;

/// The reservation of a request whose length is not declared yet (it grows with the body).
const MIN_RESERVATION: usize = 4096;

/// `bytes × per_byte`, rounded up.
fn scaled(bytes: usize, per_byte: f64) -> usize {
    (bytes as f64 * per_byte).ceil() as usize
}

/// An answer body that holds its request's memory reservation until it has been sent (or the
/// connection dropped).
#[derive(Debug)]
pub struct Reserved {
    data: Option<Bytes>,
    _reservation: Reservation,
}

impl Reserved {
    /// `data`, holding `reservation` while it is in flight.
    pub fn new(data: Vec<u8>, reservation: Reservation) -> Self {
        Self {
            data: Some(Bytes::from(data)),
            _reservation: reservation,
        }
    }
}

impl http_body::Body for Reserved {
    type Data = Bytes;
    type Error = std::convert::Infallible;

    fn poll_frame(
        mut self: std::pin::Pin<&mut Self>,
        _cx: &mut std::task::Context<'_>,
    ) -> std::task::Poll<Option<Result<http_body::Frame<Bytes>, Self::Error>>> {
        std::task::Poll::Ready(self.data.take().map(|d| Ok(http_body::Frame::data(d))))
    }

    fn is_end_stream(&self) -> bool {
        self.data.is_none()
    }

    fn size_hint(&self) -> http_body::SizeHint {
        http_body::SizeHint::with_exact(self.data.as_ref().map_or(0, |d| d.len() as u64))
    }
}

/// The `Content-Length` the request declares, if it is a number.
pub fn declared_length(headers: &HeaderMap) -> Option<u64> {
    headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok())
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{HeaderValue, StatusCode};

    fn typed(value: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::CONTENT_TYPE, HeaderValue::from_str(value).unwrap());
        h
    }

    #[test]
    fn json_media_types_are_accepted_with_parameters_and_others_are_415() {
        for ok in [
            "application/json",
            "Application/JSON; charset=utf-8",
            "application/problem+json",
        ] {
            assert_eq!(body_kind(&typed(ok)), Ok(BodyKind::Json), "{ok}");
        }
        for bad in ["text/plain", "application/xml", "json"] {
            let e = body_kind(&typed(bad)).unwrap_err();
            assert_eq!(e.status, StatusCode::UNSUPPORTED_MEDIA_TYPE, "{bad}");
            assert!(e.problem.detail.contains(bad), "{}", e.problem.detail);
        }
        assert_eq!(
            body_kind(&HeaderMap::new()).unwrap_err().status,
            StatusCode::UNSUPPORTED_MEDIA_TYPE
        );
    }

    async fn read(
        headers: &HeaderMap,
        body: &'static str,
        limit: usize,
    ) -> Result<Bytes, ApiError> {
        let settings = Settings {
            body_limit: limit,
            ..Settings::default()
        };
        let budget = MemoryBudget::new(1 << 30, std::time::Duration::ZERO);
        let mut reading = Reading::start(headers, &settings, &budget, 2.0).await?;
        let bytes = reading.read(Body::from(body), None).await?;
        assert!(reading.into_reservation().bytes() >= 2 * bytes.len());
        Ok(bytes)
    }

    #[tokio::test]
    async fn a_body_past_the_limit_is_413_whether_declared_or_counted() {
        let mut declared = HeaderMap::new();
        declared.insert(header::CONTENT_LENGTH, HeaderValue::from_static("11"));
        let e = read(&declared, "0123456789a", 10).await.unwrap_err();
        assert_eq!(e.status, StatusCode::PAYLOAD_TOO_LARGE);
        let e = read(&HeaderMap::new(), "0123456789a", 10)
            .await
            .unwrap_err();
        assert_eq!(e.status, StatusCode::PAYLOAD_TOO_LARGE);
        let ok = read(&HeaderMap::new(), "0123456789", 10).await.unwrap();
        assert_eq!(&ok[..], b"0123456789");
    }

    #[tokio::test]
    async fn a_body_that_outgrows_the_whole_budget_is_413_and_returns_its_reservation() {
        let budget = MemoryBudget::new(1 << 20, std::time::Duration::ZERO);
        let settings = Settings::default();
        let chunks: Vec<Result<Bytes, std::io::Error>> = (0..64)
            .map(|_| Ok(Bytes::from(vec![b' '; 64 << 10])))
            .collect();
        let body = Body::from_stream(futures_util::stream::iter(chunks));
        let mut reading = Reading::start(&HeaderMap::new(), &settings, &budget, 2.0)
            .await
            .unwrap();
        let e = reading.read(body, None).await.unwrap_err();
        assert_eq!(e.status, StatusCode::PAYLOAD_TOO_LARGE, "{:?}", e.problem);
        assert!(
            e.problem.detail.contains("memory budget of 1048576 bytes"),
            "{}",
            e.problem.detail
        );
        drop(reading);
        assert_eq!(budget.reserved(), 0);
    }
}
