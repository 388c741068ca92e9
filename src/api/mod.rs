//! The HTTP layer: wire types, extractors, errors, one handler file per resource, the router and
//! the OpenAPI document generated from the code.

pub mod batch;
pub mod binary;
pub mod block;
pub mod budget;
pub mod convert;
pub mod covariance;
pub mod distances;
pub mod error;
pub mod essential;
pub mod fit;
pub mod geometry_errors;
pub mod health;
pub mod iso_error;
pub mod mean;
pub mod openapi;
pub mod operation;
pub mod ops;
pub mod pipeline;
pub mod schema;
pub mod settings;
pub mod state;
pub mod trajectory;
pub mod wire;

use axum::Router;
use axum::error_handling::HandleErrorLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::{Request, Uri};
use axum::response::IntoResponse;
use error::ApiError;
use state::AppState;
use tower_http::compression::{CompressionLayer, Predicate};
use tower_http::cors::{AllowOrigin, CorsLayer};
use tower_http::decompression::RequestDecompressionLayer;
use tower_http::request_id::{PropagateRequestIdLayer, SetRequestIdLayer};
use tower_http::trace::{DefaultOnFailure, TraceLayer};
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;
use utoipa_swagger_ui::SwaggerUi;

/// The static part of the OpenAPI document; the paths come from the handlers.
#[derive(OpenApi)]
#[openapi(
    info(
        title = "rotation-service",
        description = "3D-rotation geometry over HTTP: the six distance functions of Huynh (2009), \
conversions between representations, weighted rotation fitting, essential-matrix decomposition and \
the covariance of a fitted rotation after Kanatani (1994). Angles are radians unless a request says \
\"degrees\": true; quaternions are [w, x, y, z]; matrices are row-major; R maps source onto target.",
        license(name = "MIT OR Apache-2.0")
    ),
    tags(
        (name = "distances", description = "Huynh 2009: Φ1–Φ6 between rotations"),
        (name = "rotations", description = "Conversions between representations"),
        (name = "covariance", description = "Kanatani 1994 §V: the best-fitting rotation to a noisy frame and its covariance"),
        (name = "iso-error", description = "Huynh 2009 §5.1: iso-error grids and contour plots of Φ6"),
        (name = "fitting", description = "Kanatani 1994 §II: weighted rotation fitting (SVD, polar, quaternion), translation, scale, uniqueness and covariance"),
        (name = "means", description = "Rotation means and medians (chordal, Karcher, geodesic and chordal L1) with uniqueness and spread"),
        (name = "essential", description = "Kanatani 1994 §III–IV: essential-matrix decomposition G = h × R, the twisted pair and the positive-depth choice"),
        (name = "trajectories", description = "evo's APE and RPE of an estimated trajectory against a reference, with Huynh's metrics on the rotation part"),
        (name = "operations", description = "Health and readiness")
    ),
    components(schemas(error::Problem, error::FieldError))
)]
pub struct ApiDoc;

/// The `/v1` operations: behind the API keys and the load guard.
fn v1_routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(distances::distances))
        .routes(routes!(distances::metrics_catalog))
        .routes(routes!(convert::convert))
        .routes(routes!(covariance::covariance))
        .routes(routes!(iso_error::iso_error))
        .routes(routes!(iso_error::iso_error_plot))
        .routes(routes!(fit::fit))
        .routes(routes!(essential::decompose))
        .routes(routes!(mean::mean))
        .routes(routes!(trajectory::ape))
        .routes(routes!(trajectory::rpe))
}

/// Health, readiness and metrics: always open, never shed.
fn ops_routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
        .routes(routes!(ops::metrics))
}

/// The OpenAPI document as utoipa derives it from the handlers, before [`openapi::complete`].
pub fn openapi() -> utoipa::openapi::OpenApi {
    ops_routes().merge(v1_routes()).split_for_parts().1
}

/// The OpenAPI document the service serves at `/openapi.json`: the derived one, completed with
/// what the derive attributes cannot say ([`openapi::complete`]).
///
/// # Errors
/// When the derived document lacks a schema that the completion rewrites (a test checks it).
pub fn openapi_document() -> Result<serde_json::Value, openapi::SpecError> {
    openapi::complete(serde_json::to_value(openapi()).map_err(|e| e.to_string())?)
}

/// The OpenAPI document as pretty JSON, exactly as committed in `openapi/openapi.json` and
/// served at `/openapi.json`.
pub fn openapi_json() -> String {
    let doc = openapi_document().unwrap_or_else(|e| {
        tracing::error!(error = %e, "the OpenAPI document could not be completed");
        serde_json::to_value(openapi()).unwrap_or_default()
    });
    let mut s = serde_json::to_string_pretty(&doc).unwrap_or_default();
    s.push('\n');
    s
}

/// Answers without reading the request body, so the connection cannot be reused safely: say so
/// with `Connection: close` (else a client's next request on it can fail).
fn closing(e: ApiError) -> axum::response::Response {
    let mut resp = e.into_response();
    resp.headers_mut().insert(
        axum::http::header::CONNECTION,
        axum::http::HeaderValue::from_static("close"),
    );
    resp
}

async fn not_found(uri: Uri) -> impl IntoResponse {
    closing(ApiError::not_found(uri.path()))
}

async fn method_not_allowed() -> impl IntoResponse {
    closing(ApiError::method_not_allowed())
}

/// The whole service as a router, ready to serve (tests call it with a port-0 listener).
///
/// Layers, outermost first: CORS (when configured), request id (accepted from `x-request-id` or
/// generated, echoed in the response), a trace span per request carrying the id, metrics; and
/// on the `/v1` routes the API keys (401), load shedding at the concurrency limit (503 +
/// `Retry-After`) and the request timeout (503).
pub fn app(state: AppState) -> Router {
    let (v1, _) = v1_routes().split_for_parts();
    let (mut router, _) = ops_routes().split_for_parts();
    let spec = bytes::Bytes::from(openapi_json());
    if !state.settings.metrics_on_main_listener {
        // /metrics lives on its own listener (see [`metrics_app`]); answer 404 here.
        router = router.route("/metrics", axum::routing::get(not_found));
    }
    let shed_state = state.clone();
    let load_guard = tower::ServiceBuilder::new()
        .layer(HandleErrorLayer::new(move |error: tower::BoxError| {
            let state = shed_state.clone();
            async move { ops::overload_response(&state, &error) }
        }))
        .load_shed()
        .layer(tower::limit::GlobalConcurrencyLimitLayer::with_semaphore(
            state.limiter.clone(),
        ))
        .timeout(state.settings.request_timeout);
    let v1 = v1
        .route_layer(RequestDecompressionLayer::new().gzip(true).zstd(true))
        .route_layer(axum::middleware::from_fn(ops::check_content_encoding))
        .route_layer(load_guard)
        .route_layer(axum::middleware::from_fn_with_state(
            state.clone(),
            ops::authenticate,
        ));
    let body_limit = state.settings.body_limit;
    let router = router
        .merge(v1)
        .route(
            "/openapi.json",
            axum::routing::get(move || {
                let spec = spec.clone();
                async move {
                    (
                        [(axum::http::header::CONTENT_TYPE, "application/json")],
                        spec,
                    )
                }
            }),
        )
        .merge(SwaggerUi::new("/docs").config(utoipa_swagger_ui::Config::from("/openapi.json")))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            ops::record_metrics,
        ))
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(
            TraceLayer::new_for_http()
                // A 5xx here is a 503 of load shedding, the timeout or the memory budget:
                // expected under load, so a warning rather than an error.
                .on_failure(DefaultOnFailure::new().level(tracing::Level::WARN))
                .make_span_with(|req: &Request<_>| {
                    let path = req
                        .extensions()
                        .get::<axum::extract::MatchedPath>()
                        .map_or_else(|| req.uri().path(), |p| p.as_str());
                    let id = req
                        .headers()
                        .get("x-request-id")
                        .and_then(|v| v.to_str().ok())
                        .unwrap_or("");
                    tracing::info_span!(
                        "request",
                        method = req.method().as_str(),
                        path,
                        request_id = id
                    )
                }),
        )
        .layer(SetRequestIdLayer::x_request_id(ops::MakeId::default()))
        .layer(
            CompressionLayer::new()
                .gzip(true)
                .zstd(true)
                .quality(tower_http::CompressionLevel::Fastest)
                .compress_when(
                    tower_http::compression::predicate::SizeAbove::new(
                        state.settings.compress_min_bytes,
                    )
                    .and(tower_http::compression::predicate::NotForContentType::GRPC),
                ),
        );
    let router = match cors_layer(&state.settings.cors_origins) {
        Some(cors) => router.layer(cors),
        None => router,
    };
    router.with_state(state)
}

/// The router of the separate metrics listener (`--metrics-bind`).
pub fn metrics_app(state: AppState) -> Router {
    Router::new()
        .route("/metrics", axum::routing::get(ops::metrics))
        .fallback(not_found)
        .with_state(state)
}

fn cors_layer(origins: &[String]) -> Option<CorsLayer> {
    if origins.is_empty() {
        return None;
    }
    let layer = CorsLayer::new()
        .allow_methods([axum::http::Method::GET, axum::http::Method::POST])
        .allow_headers([
            axum::http::header::CONTENT_TYPE,
            axum::http::header::AUTHORIZATION,
            axum::http::header::ACCEPT,
        ])
        .expose_headers([axum::http::HeaderName::from_static("x-request-id")]);
    if origins.iter().any(|o| o == "*") {
        return Some(layer.allow_origin(AllowOrigin::any()));
    }
    let list: Vec<axum::http::HeaderValue> = origins
        .iter()
        .filter_map(|o| axum::http::HeaderValue::from_str(o).ok())
        .collect();
    Some(layer.allow_origin(AllowOrigin::list(list)))
}
