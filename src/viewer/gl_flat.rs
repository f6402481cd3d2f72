//! The window's direct painter of [`FlatBatch`]es (a large scene's springs
//! and particles, the grid's lines): one OpenGL paint callback per frame drawing the lines
//! with `GL_LINES` and the particle squares as triangles, with a shader of
//! its own — position and vertex colour only: no texture sample, no
//! blending, no dithering, no anti-aliasing feather.
//!
//! Why: egui draws everything as textured, alpha-blended triangles, so a
//! 1-pixel spring becomes a thin quad of two triangles whose every
//! fragment samples the font texture and blends. Under Mesa's llvmpipe
//! (software rendering) the cost of a primitive is dominated by that
//! fragment work over the 4×4-pixel blocks it touches, and cloth-32's
//! 5 826 springs as egui quads cost more than everything else in the
//! frame together. A line primitive with a flat shader draws the same
//! pixels for a fraction of it (the numbers are in the commit log and the
//! README's "Viewer" section).
//!
//! The vertices are in screen points; the vertex shader maps the callback's
//! viewport (its rectangle in points) to clip space the way egui's own
//! shader maps the screen. egui_glow sets the viewport and the scissor
//! (the painter's clip rectangle) before the callback and restores its own
//! state (program, vertex array, blending) after it.
//!
//! [`clear_shape`] fills a rectangle the same way the window's background
//! is filled: a `glClear` restricted by the scissor (the callback's clip
//! rectangle) to the rectangle, no shader of egui's per pixel.

use super::draw::{FlatBatch, FlatPainter, FlatVertex};
use eframe::egui_glow::{CallbackFn, ShaderVersion};
use eframe::glow::{self, HasContext as _};
use std::sync::Arc;

/// The GL objects of the painter (names only: plain integers, shareable).
#[derive(Clone, Copy)]
struct Resources {
    program: glow::Program,
    vao: glow::VertexArray,
    vbo: glow::Buffer,
    origin: glow::UniformLocation,
    size: glow::UniformLocation,
}

const VERTEX: &str = r#"
uniform vec2 u_origin;
uniform vec2 u_size;
IN vec2 a_pos;
IN vec4 a_color;
OUT vec4 v_color;
void main() {
    vec2 p = (a_pos - u_origin) / u_size;
    gl_Position = vec4(2.0 * p.x - 1.0, 1.0 - 2.0 * p.y, 0.0, 1.0);
    v_color = a_color;
}
"#;

const FRAGMENT: &str = r#"
IN vec4 v_color;
#if NEW_SHADER_INTERFACE
out vec4 f_color;
#define gl_FragColor f_color
#endif
void main() {
    gl_FragColor = v_color;
}
"#;

/// Compile and link the program; create the vertex array and buffer.
///
/// # Safety
/// `gl` must be the current context of the window.
unsafe fn create(gl: &glow::Context) -> Result<Resources, String> {
    let version = ShaderVersion::get(gl);
    let header = format!(
        "{}#define NEW_SHADER_INTERFACE {}\n{}{}\n",
        version.version_declaration(),
        i32::from(version.is_new_shader_interface()),
        if version.is_embedded() {
            "precision mediump float;\n"
        } else {
            ""
        },
        if version.is_new_shader_interface() {
            "#define IN in\n#define OUT out"
        } else {
            "#define IN attribute\n#define OUT varying"
        },
    );
    // SAFETY: GL calls on the current context with objects created here.
    unsafe {
        let program = gl.create_program()?;
        let mut shaders = Vec::new();
        for (kind, body) in [
            (glow::VERTEX_SHADER, VERTEX),
            (glow::FRAGMENT_SHADER, FRAGMENT),
        ] {
            let shader = gl.create_shader(kind)?;
            let source = if kind == glow::FRAGMENT_SHADER {
                // A fragment shader has no inputs called attributes.
                header.replace("#define IN attribute", "#define IN varying") + body
            } else {
                header.clone() + body
            };
            gl.shader_source(shader, &source);
            gl.compile_shader(shader);
            if !gl.get_shader_compile_status(shader) {
                return Err(format!("shader: {}", gl.get_shader_info_log(shader)));
            }
            gl.attach_shader(program, shader);
            shaders.push(shader);
        }
        gl.bind_attrib_location(program, 0, "a_pos");
        gl.bind_attrib_location(program, 1, "a_color");
        gl.link_program(program);
        if !gl.get_program_link_status(program) {
            return Err(format!("program: {}", gl.get_program_info_log(program)));
        }
        for shader in shaders {
            gl.detach_shader(program, shader);
            gl.delete_shader(shader);
        }
        let origin = gl
            .get_uniform_location(program, "u_origin")
            .ok_or("no uniform u_origin")?;
        let size = gl
            .get_uniform_location(program, "u_size")
            .ok_or("no uniform u_size")?;
        let vao = gl.create_vertex_array()?;
        let vbo = gl.create_buffer()?;
        gl.bind_vertex_array(Some(vao));
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(vbo));
        let stride = std::mem::size_of::<FlatVertex>() as i32;
        gl.enable_vertex_attrib_array(0);
        gl.vertex_attrib_pointer_f32(0, 2, glow::FLOAT, false, stride, 0);
        gl.enable_vertex_attrib_array(1);
        gl.vertex_attrib_pointer_f32(1, 4, glow::UNSIGNED_BYTE, true, stride, 8);
        gl.bind_vertex_array(None);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
        Ok(Resources {
            program,
            vao,
            vbo,
            origin,
            size,
        })
    }
}

/// Draw `batch` into the callback's viewport `view` (points).
///
/// # Safety
/// `gl` must be the current context, the one `r` was created on.
unsafe fn draw(gl: &glow::Context, r: &Resources, view: egui::Rect, batch: &FlatBatch) {
    let vertices: Vec<FlatVertex> = batch
        .lines
        .iter()
        .chain(&batch.triangles)
        .copied()
        .collect();
    if vertices.is_empty() {
        return;
    }
    // SAFETY: FlatVertex is repr(C), 12 bytes ([f32; 2] then [u8; 4]) with
    // no padding, so its slice is a valid byte slice of that length.
    let bytes = unsafe {
        std::slice::from_raw_parts(
            vertices.as_ptr().cast::<u8>(),
            std::mem::size_of_val(vertices.as_slice()),
        )
    };
    // SAFETY: GL calls on the current context with objects of `r`.
    unsafe {
        gl.disable(glow::BLEND);
        gl.use_program(Some(r.program));
        gl.uniform_2_f32(Some(&r.origin), view.min.x, view.min.y);
        gl.uniform_2_f32(Some(&r.size), view.width(), view.height());
        gl.bind_vertex_array(Some(r.vao));
        gl.bind_buffer(glow::ARRAY_BUFFER, Some(r.vbo));
        gl.buffer_data_u8_slice(glow::ARRAY_BUFFER, bytes, glow::STREAM_DRAW);
        let lines = batch.lines.len() as i32;
        if lines > 0 {
            gl.draw_arrays(glow::LINES, 0, lines);
        }
        let triangles = batch.triangles.len() as i32;
        if triangles > 0 {
            gl.draw_arrays(glow::TRIANGLES, lines, triangles);
        }
        gl.bind_vertex_array(None);
        gl.bind_buffer(glow::ARRAY_BUFFER, None);
        gl.enable(glow::BLEND);
    }
}

/// The flat painter of the window whose GL context is `gl`, or the reason
/// it cannot be made (the viewer then draws everything through egui).
pub(crate) fn flat_painter(gl: &glow::Context) -> Result<FlatPainter, String> {
    // SAFETY: called from eframe's creation context, where `gl` is current.
    let resources = unsafe { create(gl)? };
    Ok(Arc::new(
        move |painter: &egui::Painter, batch: FlatBatch| {
            let batch = Arc::new(batch);
            let callback = CallbackFn::new(move |info, p| {
                // SAFETY: egui_glow runs callbacks with its context current,
                // the window's context the resources were created on.
                unsafe { draw(p.gl(), &resources, info.viewport, &batch) }
            });
            painter.add(egui::PaintCallback {
                rect: painter.clip_rect(),
                callback: Arc::new(callback),
            });
        },
    ))
}

/// A paint callback filling `rect` (points) with `color` by a scissored
/// `glClear`: the same pixels as egui's opaque rectangle fill of `rect`
/// (egui's framebuffer holds gamma-encoded colours, so do the clear's),
/// without egui's textured, blended triangles.
pub(crate) fn clear_shape(rect: egui::Rect, color: egui::Color32) -> egui::Shape {
    let [r, g, b, a] = color.to_normalized_gamma_f32();
    let callback = CallbackFn::new(move |info, p| {
        let clip = info.clip_rect_in_pixels();
        let gl = p.gl();
        // SAFETY: egui_glow runs callbacks with its context current; the
        // scissor test is on (egui_glow's painting state), and the scissor
        // is set here to the callback's clip rectangle explicitly.
        unsafe {
            gl.enable(glow::SCISSOR_TEST);
            gl.scissor(
                clip.left_px,
                clip.from_bottom_px,
                clip.width_px,
                clip.height_px,
            );
            gl.clear_color(r, g, b, a);
            gl.clear(glow::COLOR_BUFFER_BIT);
        }
    });
    egui::Shape::Callback(egui::PaintCallback {
        rect,
        callback: Arc::new(callback),
    })
}
