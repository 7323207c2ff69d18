"""HTTP layer: one router per resource; routers translate HTTP into service calls."""
