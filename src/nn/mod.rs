//! Neural-network pieces written out over `gemm`. TODO(nn helper).
