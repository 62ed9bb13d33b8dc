use dioptra::gpu::shader::{self, ShaderError, SHADER_SOURCES};

#[test]
fn broken_glsl_reports_file_and_line() {
    let src =
        "#version 460\n\nlayout(location = 0) out vec4 o;\nvoid main() { o = undefined_thing; }\n";
    let err = shader::compile_glsl("broken.frag", src).unwrap_err();
    let text = err.to_string();
    eprintln!("{text}");
    assert!(text.starts_with("shaders/broken.frag:4: "), "{text}");
    assert!(text.contains("undefined_thing"), "{text}");
    assert!(!text.contains('\n'), "one line expected: {text:?}");
    match err {
        ShaderError::Compile { line, .. } => assert_eq!(line, 4),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn missing_include_is_an_error() {
    let src = "#version 460\n#include \"nope.glsl\"\nvoid main() {}\n";
    let text = shader::compile_glsl("inc.comp", src)
        .unwrap_err()
        .to_string();
    eprintln!("{text}");
    assert!(text.starts_with("shaders/inc.comp:2: "), "{text}");
}

#[test]
fn include_works() {
    let src = "#version 460\n#include \"common.glsl\"\nlayout(local_size_x = MAX_VIEWS) in;\nvoid main() {}\n";
    shader::compile_glsl("inc_ok.comp", src).expect("include of common.glsl");
}

#[test]
fn all_registered_shaders_compile() {
    for (name, _) in SHADER_SOURCES {
        if name.ends_with(".glsl") {
            continue; // include-only
        }
        let spirv = shader::compile_registered(name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(spirv[0], 0x0723_0203, "{name}: not SPIR-V");
    }
}
