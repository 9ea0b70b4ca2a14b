//! Compiles the ONNX message definitions (third_party/onnx/onnx.proto) into Rust with
//! prost; protox parses the .proto in Rust, so no `protoc` is needed.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=third_party/onnx/onnx.proto");
    let files = protox::compile(["onnx.proto"], ["third_party/onnx"])?;
    prost_build::Config::new().compile_fds(files)?;
    Ok(())
}
