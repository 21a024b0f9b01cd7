//! solidtex JSON pipelines: parse, validate into a plan, run stages in order.
