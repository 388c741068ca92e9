//! The OpenAPI description that every `POST /v1` operation shares, written once.

/// The `POST /v1` operations of one tag: each handler under the `#[utoipa::path]` they all have
/// (`post`, the tag, a JSON request body, the operation's own answers and then
/// [`ErrorResponses`](crate::api::error::ErrorResponses)), so that an operation states only its
/// path, its request body (type, description, example) and its answers.
///
/// The answers are `responses(...)` as in `#[utoipa::path]`, or `json_or_svg(description, Type)`:
/// the 200 of `Type` as JSON or a figure as SVG, as `Accept` asks, and the 406 of an `Accept`
/// that allows neither.
macro_rules! post_operations {
    (
        tag = $tag:tt;
        $(
            path = $path:tt,
            request_body $body:tt,
            $answers:ident $answer_list:tt;
            $(#[$attr:meta])*
            pub async fn $name:ident $params:tt -> $ret:ty $handler:block
        )+
    ) => {
        $(
            $crate::api::operation::post_operations! {
                @operation $tag, $path, $body, $answers $answer_list,
                $(#[$attr])* pub async fn $name $params -> $ret $handler
            }
        )+
    };
    (@operation $tag:tt, $path:tt, $body:tt, json_or_svg($description:tt, $json:tt), $($handler:tt)*) => {
        $crate::api::operation::post_operations! {
            @operation $tag, $path, $body, responses(
                (status = 200, description = $description, content(
                    ($json = "application/json"),
                    (String = "image/svg+xml")
                )),
                (status = 406, description = "`Accept` allows neither application/json nor image/svg+xml", body = crate::api::error::Problem, content_type = "application/problem+json")
            ), $($handler)*
        }
    };
    (@operation $tag:tt, $path:tt, ($($body:tt)*), responses($($answers:tt)*), $($handler:tt)*) => {
        #[utoipa::path(
            post,
            path = $path,
            tag = $tag,
            request_body(content_type = "application/json", $($body)*),
            responses($($answers)*, crate::api::error::ErrorResponses)
        )]
        $($handler)*
    };
}

pub(crate) use post_operations;
