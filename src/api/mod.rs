//! The HTTP layer: wire types, extractors, errors, one handler file per resource, the router and
//! the OpenAPI document generated from the code.

pub mod batch;
pub mod convert;
pub mod distances;
pub mod error;
pub mod essential;
pub mod extract;
pub mod fit;
pub mod health;
pub mod problems;
pub mod schema;
pub mod state;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::{Request, Uri};
use axum::response::IntoResponse;
use error::ApiError;
use state::AppState;
use tower_http::trace::TraceLayer;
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
        (name = "fitting", description = "Kanatani 1994 §II: weighted rotation fitting (SVD, polar, quaternion), translation, scale, uniqueness and covariance"),
        (name = "essential", description = "Kanatani 1994 §III–IV: essential-matrix decomposition G = h × R, the twisted pair and the positive-depth choice"),
        (name = "operations", description = "Health and readiness")
    ),
    components(schemas(error::Problem, error::FieldError))
)]
pub struct ApiDoc;

fn routes() -> OpenApiRouter<AppState> {
    OpenApiRouter::with_openapi(ApiDoc::openapi())
        .routes(routes!(distances::distances))
        .routes(routes!(distances::metrics_catalog))
        .routes(routes!(convert::convert))
        .routes(routes!(fit::fit))
        .routes(routes!(essential::decompose))
        .routes(routes!(health::healthz))
        .routes(routes!(health::readyz))
}

/// The OpenAPI document the service serves at `/openapi.json`.
pub fn openapi() -> utoipa::openapi::OpenApi {
    routes().split_for_parts().1
}

/// The OpenAPI document as pretty JSON, exactly as committed in `openapi/openapi.json`.
pub fn openapi_json() -> String {
    let mut s = openapi().to_pretty_json().unwrap_or_default();
    s.push('\n');
    s
}

async fn not_found(uri: Uri) -> impl IntoResponse {
    ApiError::not_found(uri.path())
}

async fn method_not_allowed() -> impl IntoResponse {
    ApiError::method_not_allowed()
}

/// The whole service as a router, ready to serve (tests call it with a port-0 listener).
pub fn app(state: AppState) -> Router {
    let (router, spec) = routes().split_for_parts();
    let body_limit = state.config.body_limit;
    router
        .merge(SwaggerUi::new("/docs").url("/openapi.json", spec))
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(
            TraceLayer::new_for_http().make_span_with(|req: &Request<_>| {
                let path = req
                    .extensions()
                    .get::<axum::extract::MatchedPath>()
                    .map(|p| p.as_str().to_owned())
                    .unwrap_or_else(|| req.uri().path().to_owned());
                tracing::info_span!("request", method = %req.method(), path = %path)
            }),
        )
        .with_state(state)
}
