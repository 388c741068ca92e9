//! The one request pipeline of every `POST /v1` operation:
//!
//! ```text
//! negotiate ─ decode ───────────────── validate + solve ─────────── encode
//! (Accept)    JSON bytes → typed req.   geometry, one item or a       JSON (or a plot)
//!             (415/413/400/422)         list in parallel (422 /        + items per request
//!                                       per-item {"error"})            for the metrics
//! ```
//!
//! An operation is its typed request (serde, decoded by [`Input`]), a solver (`FnOnce(request) →
//! answer`) and the formats it offers; [`Call::run`] does the rest: the content type, the body
//! as read under the limit, the decoding, running the work on the blocking pool when the body is
//! large, the encoding, the `Content-Type`, `Vary` and the item count.

pub mod body;
pub mod json;
pub mod list;
pub mod negotiate;
pub mod parallel;

pub use list::{
    Entry, ErrorEntry, ItemMode, Items, Lenient, OneOrMany, OneOrManyAnswer, Parsed, Results,
    Strict, rebase,
};
pub use negotiate::Format;

use super::binary;
use super::error::ApiError;
use super::settings::Settings;
use super::state::AppState;
use axum::extract::{FromRequest, Request};
use axum::http::{HeaderMap, HeaderValue, header};
use axum::response::{IntoResponse, Response};
use body::BodyKind;
use serde::Serialize;
use std::sync::Arc;

/// How many items an answer carries (rotations, pairs, problems, matrices, frames, grid values):
/// recorded in the `rotsvc_items_per_request` histogram for every route.
#[derive(Debug, Clone, Copy)]
pub struct ItemCount(pub usize);

/// An answer that knows its item count.
pub trait Counted {
    /// The number of items.
    fn item_count(&self) -> usize;
}

/// A response body already encoded, with its media type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Encoded {
    /// The `Content-Type` of `body`.
    pub content_type: &'static str,
    /// The bytes.
    pub body: Vec<u8>,
}

impl Encoded {
    /// `value` as `application/json`, in a buffer sized for `items` numbers of up to 24
    /// characters, so that a million-value answer is not copied through a dozen reallocations.
    ///
    /// # Errors
    /// 422 (never expected) when serialisation fails.
    pub fn json<T: Serialize>(value: &T, items: usize) -> Result<Self, ApiError> {
        let mut body = Vec::with_capacity(items.saturating_mul(24).saturating_add(256));
        serde_json::to_writer(&mut body, value)
            .map(|()| Self {
                content_type: Format::Json.media_type(),
                body,
            })
            .map_err(|e| ApiError::invalid("", format!("the result could not be serialised: {e}")))
    }
}

impl Encoded {
    /// `value` as an NPZ archive (`application/x-npz`): its numeric arrays as `<f8` members
    /// named by their JSON place, the rest in `response.json` (see [`binary::npz`]).
    ///
    /// # Errors
    /// 422 (never expected) when serialisation fails.
    pub fn npz<T: Serialize>(value: &T) -> Result<Self, ApiError> {
        Ok(Self {
            content_type: Format::Npz.media_type(),
            body: binary::encode_npz(value)?,
        })
    }
}

/// What a solver returns: its answer as data, encoded in the negotiated format.
pub trait Answer: Send + 'static {
    /// The number of items, for the metrics.
    fn item_count(&self) -> usize;
    /// The encoded body.
    ///
    /// # Errors
    /// When the answer cannot be written in `format` (never expected for offered formats).
    fn encode(self, format: Format) -> Result<Encoded, ApiError>;
}

impl<T: Serialize + Counted + Send + 'static> Answer for T {
    fn item_count(&self) -> usize {
        Counted::item_count(self)
    }

    fn encode(self, format: Format) -> Result<Encoded, ApiError> {
        match format {
            Format::Npz => Encoded::npz(&self),
            Format::Json | Format::Svg => {
                let items = Counted::item_count(&self);
                Encoded::json(&self, items)
            }
        }
    }
}

/// The answer of an operation that also draws itself ([`Format::Svg`]).
#[derive(Debug)]
pub enum Rendered<T> {
    /// The answer as data.
    Data(T),
    /// The plot, and the number of items it shows.
    Svg {
        /// The SVG document.
        svg: String,
        /// Items plotted.
        items: usize,
    },
}

impl<T: Serialize + Counted + Send + 'static> Answer for Rendered<T> {
    fn item_count(&self) -> usize {
        match self {
            Rendered::Data(t) => Counted::item_count(t),
            Rendered::Svg { items, .. } => *items,
        }
    }

    fn encode(self, format: Format) -> Result<Encoded, ApiError> {
        match self {
            Rendered::Data(t) => Answer::encode(t, format),
            Rendered::Svg { svg, .. } => Ok(Encoded {
                content_type: Format::Svg.media_type(),
                body: svg.into_bytes(),
            }),
        }
    }
}

/// A request body in one of the encodings the service reads, ready to be decoded into a typed
/// request.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// A JSON document.
    Json(&'a [u8]),
    /// A `multipart/form-data` body taken apart: the `request` JSON part, NPY arrays and files
    /// at their dotted places (api.md "Binary arrays"), written into the same typed requests as
    /// JSON.
    Multipart(&'a binary::Parts),
}

/// The top-level keys whose NPY parts carry independent problems on a leading axis
/// (`problems.source` (P, N, 3), `frames.vectors` (P, 3, 3)).
const LIST_KEYS: &[&str] = &["problems", "frames"];

/// A typed request as the pipeline reads it: from JSON ([`json::Decode`]) or from multipart
/// parts, whose arrays fill its [`binary::Slots`].
pub trait TypedRequest: json::Decode + binary::Slots {}

impl<T: json::Decode + binary::Slots> TypedRequest for T {}

/// The typed request of any encoding: [`Input::decode`] as a function, for [`Call::run`].
///
/// # Errors
/// As [`Input::decode`].
pub fn decode<T: TypedRequest>(input: Input<'_>) -> Result<T, ApiError> {
    input.decode()
}

/// A body read as one of two shapes: one item, or a list.
#[derive(Debug)]
pub enum OneOrList<O, L> {
    /// The single-item shape.
    One(O),
    /// The list shape.
    List(L),
}

impl Input<'_> {
    /// The typed request.
    ///
    /// # Errors
    /// 400 for a malformed body; 422 naming the element of the wrong shape (items of a list
    /// excepted: they carry their own errors, see [`Items`]).
    pub fn decode<T: TypedRequest>(self) -> Result<T, ApiError> {
        match self {
            Input::Json(bytes) => json::decode(bytes),
            Input::Multipart(parts) => binary::decode(parts, LIST_KEYS),
        }
    }

    /// The list shape `L` when the request has the top-level key `key`, else the one-item
    /// shape `O`.
    ///
    /// # Errors
    /// As [`Input::decode`], for the shape the request has.
    pub fn decode_one_or_list<O: TypedRequest, L: TypedRequest>(
        self,
        key: &str,
    ) -> Result<OneOrList<O, L>, ApiError> {
        match self {
            Input::Json(bytes) => json::decode_one_or_many(bytes, key),
            Input::Multipart(parts) => {
                if binary::has_key(parts, key) {
                    binary::decode(parts, LIST_KEYS).map(OneOrList::List)
                } else {
                    binary::decode(parts, LIST_KEYS).map(OneOrList::One)
                }
            }
        }
    }

    /// One item (at the root), or the list `L` when the request has the top-level key `key`,
    /// its items taken out by `items`.
    ///
    /// # Errors
    /// As [`Input::decode`], for the shape the request has.
    pub fn decode_one_or_many<T: TypedRequest, L: TypedRequest>(
        self,
        key: &'static str,
        items: impl FnOnce(L) -> Items<T>,
    ) -> Result<OneOrMany<T>, ApiError> {
        Ok(match self.decode_one_or_list::<T, L>(key)? {
            OneOrList::One(item) => OneOrMany::One { item, at: "" },
            OneOrList::List(list) => OneOrMany::Many {
                items: items(list),
                key,
            },
        })
    }
}

/// What a solver knows besides its request: the service's settings and the negotiated format.
#[derive(Debug, Clone)]
pub struct Context {
    /// The settings of the service.
    pub settings: Arc<Settings>,
    /// The format the answer will be encoded in.
    pub format: Format,
}

impl Context {
    /// The largest number of items in one request.
    pub fn max_items(&self) -> usize {
        self.settings.max_items
    }
}

/// How an operation is run.
#[derive(Debug, Clone, Copy)]
pub struct Profile {
    /// The formats it answers in, in the order preferred on a tie.
    pub offers: &'static [Format],
    /// Run on the blocking pool whatever the body's size (for work that grows with what the
    /// request asks for rather than with its length, like a 1000 × 1000 grid).
    pub always_blocking: bool,
    /// Bytes of memory the operation holds at its peak per byte of a JSON body: the body, the
    /// decoded arrays, the answer and its encoding (measured: README "Memory budget"). What does
    /// not grow with the body is the request's [`Footprint`].
    pub memory_per_body_byte: f64,
}

/// JSON (or NPZ on request) answers, computed off the async runtime when the body is large.
pub const DATA: Profile = Profile {
    offers: &[Format::Json, Format::Npz],
    always_blocking: false,
    memory_per_body_byte: 2.0,
};

/// Bytes held per byte of a multipart body at its peak: the body (whose `f8` payloads the
/// request's arrays view in place) and the arrays converted from `<f4` or Fortran-order parts
/// (twice the payload for `<f4`); the answer is the request's [`Footprint`]. Measured by
/// `bench/memory_factors.py`: 1.15 for the 1e6-pair geodesic request, 3.4 with all six metrics
/// and an NPZ answer, 3.5 for 1e5 fit problems (both with their answers' footprints beside).
const MULTIPART_PER_BODY_BYTE: f64 = 3.0;

/// Working memory of a typed request that does not grow with its body (a cross product of two
/// short batches, a fine grid), reserved from the memory budget before it is solved.
pub trait Footprint {
    /// Bytes beyond [`Profile::memory_per_body_byte`] times the body.
    fn extra_bytes(&self) -> usize {
        0
    }
}

/// Working memory that each item of a list holds beyond its share of the body: its answer and
/// the answer's encoding (measured per operation by `bench/memory_factors.py`; README "Memory
/// budget").
pub trait ItemFootprint {
    /// Bytes per item.
    const BYTES_PER_ITEM: usize = 0;
}

impl<T: ItemFootprint> Footprint for OneOrMany<T> {
    fn extra_bytes(&self) -> usize {
        let items = match self {
            OneOrMany::One { .. } => 1,
            OneOrMany::Many { items, .. } => items.len(),
        };
        items.saturating_mul(T::BYTES_PER_ITEM)
    }
}

/// One `POST /v1` request as the pipeline receives it: the state, the headers and the body, not
/// read yet (it is read only once its memory is reserved).
#[derive(Debug)]
pub struct Call {
    state: AppState,
    headers: HeaderMap,
    body: axum::body::Body,
}

impl FromRequest<AppState> for Call {
    type Rejection = std::convert::Infallible;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        let (parts, body) = req.into_parts();
        Ok(Self {
            state: state.clone(),
            headers: parts.headers,
            body,
        })
    }
}

impl Call {
    /// The settings of the service.
    pub fn settings(&self) -> &Arc<Settings> {
        &self.state.settings
    }

    /// Runs the pipeline: negotiates a format among `profile.offers` (406), checks the content
    /// type (415), reserves the request's memory (413 past the body limit or the whole budget,
    /// 503 when there is no room), reads the body (408 when it does not arrive in time),
    /// decodes it with `decode`, reserves the request's [`Footprint`], solves it with `solve`
    /// (given the settings and the negotiated format) and encodes the answer. The reservation
    /// is held until the answer has been sent.
    ///
    /// Bodies from the blocking threshold (or every body, with `always_blocking`) are decoded
    /// and solved on the blocking pool carrying the request's span, so that the async workers
    /// keep answering `/healthz` while a million-pair request computes.
    pub async fn run<Req, A>(
        self,
        profile: Profile,
        decode: impl FnOnce(Input<'_>) -> Result<Req, ApiError> + Send + 'static,
        solve: impl FnOnce(Req, &Context) -> Result<A, ApiError> + Send + 'static,
    ) -> Response
    where
        Req: Footprint + Send + 'static,
        A: Answer,
    {
        let vary = profile.offers.len() > 1;
        let mut resp = match self.answer(profile, decode, solve).await {
            Ok(resp) => resp,
            Err(e) => e.into_response(),
        };
        if vary {
            resp.headers_mut()
                .insert(header::VARY, HeaderValue::from_static("accept"));
        }
        resp
    }

    /// [`Call::run`] for a solver that needs only the request and the largest number of items
    /// in one request.
    pub async fn run_limited<Req, A>(
        self,
        profile: Profile,
        decode: impl FnOnce(Input<'_>) -> Result<Req, ApiError> + Send + 'static,
        solve: impl FnOnce(Req, usize) -> Result<A, ApiError> + Send + 'static,
    ) -> Response
    where
        Req: Footprint + Send + 'static,
        A: Answer,
    {
        self.run(profile, decode, move |request, ctx| {
            solve(request, ctx.max_items())
        })
        .await
    }

    async fn answer<Req, A>(
        self,
        profile: Profile,
        decode: impl FnOnce(Input<'_>) -> Result<Req, ApiError> + Send + 'static,
        solve: impl FnOnce(Req, &Context) -> Result<A, ApiError> + Send + 'static,
    ) -> Result<Response, ApiError>
    where
        Req: Footprint + Send + 'static,
        A: Answer,
    {
        let Call {
            state,
            headers,
            body,
        } = self;
        let settings = state.settings.clone();
        let checks = async {
            let format = negotiate::negotiate(&headers, profile.offers)?;
            let kind = body::body_kind(&headers)?;
            let per_byte = match kind {
                BodyKind::Json => profile.memory_per_body_byte,
                // NPY payloads decode to at least their own size (twice it for `<f4`), where
                // JSON text decodes to a fraction of it.
                BodyKind::Multipart(_) => profile.memory_per_body_byte.max(MULTIPART_PER_BODY_BYTE),
            };
            let reading =
                body::Reading::start(&headers, &settings, &state.budget, per_byte).await?;
            Ok::<_, ApiError>((format, kind, reading))
        };
        let (format, kind, mut reading) = match checks.await {
            Ok(ok) => ok,
            Err(e) => {
                // Refused before the body is read: the client may still be sending it.
                body::drain_in_background(body, &settings);
                return Err(e);
            }
        };
        let aligner = match &kind {
            BodyKind::Multipart(content_type) => binary::multipart::boundary_of(content_type)
                .ok()
                .map(|b| binary::align::Aligner::new(&b)),
            BodyKind::Json => None,
        };
        let bytes = reading.read(body, aligner).await?;
        let mut reservation = reading.into_reservation();
        let blocking = profile.always_blocking || bytes.len() >= settings.blocking_threshold;
        let request = run_job(
            move || match kind {
                BodyKind::Json => decode(Input::Json(&bytes)),
                BodyKind::Multipart(content_type) => {
                    let parts = binary::parse_multipart(bytes, &content_type)?;
                    decode(Input::Multipart(&parts))
                } // The body is dropped here: what the request keeps of it is the views of its
                  // arrays.
            },
            blocking,
        )
        .await?;
        let extra = request.extra_bytes();
        if extra > 0 {
            let total = reservation.bytes().saturating_add(extra);
            reservation
                .grow_to(total)
                .await
                .map_err(|e| ApiError::over_budget(&e))?;
        }
        let context = Context { settings, format };
        let (encoded, items) = run_job(
            move || {
                let answer = solve(request, &context)?;
                let items = answer.item_count();
                Ok((answer.encode(context.format)?, items))
            },
            blocking,
        )
        .await?;
        let mut resp = axum::response::Response::new(axum::body::Body::new(body::Reserved::new(
            encoded.body,
            reservation,
        )));
        resp.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static(encoded.content_type),
        );
        resp.extensions_mut().insert(ItemCount(items));
        Ok(resp)
    }
}

/// Runs `job` here, or on the blocking pool carrying the current span; a job that panicked is
/// logged and answered 500 (never expected: request data cannot panic the solvers).
async fn run_job<T: Send + 'static>(
    job: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
    blocking: bool,
) -> Result<T, ApiError> {
    if !blocking {
        return job();
    }
    let span = tracing::Span::current();
    match tokio::task::spawn_blocking(move || span.in_scope(job)).await {
        Ok(r) => r,
        Err(e) => {
            tracing::error!(error = %e, "request worker failed");
            Err(ApiError::internal())
        }
    }
}
