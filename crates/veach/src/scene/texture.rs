//! Textures as glTF 2.0 defines them: images of RGBA8 texels (UV (0, 0) the top-left corner
//! of the first texel), sampled through a sampler's wrap modes and filter, with a texture
//! transform (`KHR_texture_transform`) and a texture coordinate set each.

use glam::{Vec2, Vec3, Vec4};

/// An image as decoded: RGBA8 texels, row-major, the top row first, as the file stores them
/// (sRGB-encoded or linear as the texture's use says: base colour, emissive and specular
/// colour are sRGB, the others linear).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// The image's name or URI, for messages and `veach info`.
    pub name: String,
    /// Width in texels.
    pub width: u32,
    /// Height in texels.
    pub height: u32,
    /// The texels.
    pub texels: Vec<[u8; 4]>,
    /// What the file held (e.g. "PNG RGBA8"), for `veach info`.
    pub format: String,
}

/// A sampler's wrap mode along one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Wrap {
    /// REPEAT (10497): the image tiles.
    #[default]
    Repeat,
    /// MIRRORED_REPEAT (33648): the image tiles, every other copy mirrored.
    MirroredRepeat,
    /// CLAMP_TO_EDGE (33071): the edge texels extend.
    ClampToEdge,
}

/// A sampler's filter (the magnification filter; minification is bilinear on level 0, or
/// nearest where the sampler asks for nearest).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Filter {
    /// The texel the point falls in.
    Nearest,
    /// Bilinear between the four nearest texel centres (at (i + 0.5) / width).
    #[default]
    Linear,
}

/// A material's use of a texture (a glTF `textureInfo` with its sampler).
#[derive(Clone, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into [`crate::Scene::textures`].
    pub texture: u32,
    /// The texture coordinate set: 0 (`TEXCOORD_0`) or 1 (`TEXCOORD_1`).
    pub tex_coord: u32,
    /// Wrap mode along u.
    pub wrap_s: Wrap,
    /// Wrap mode along v.
    pub wrap_t: Wrap,
    /// Filter.
    pub filter: Filter,
    /// `KHR_texture_transform` as a 2 × 3 matrix: uv' = M · (u, v, 1) (identity without it).
    pub transform: [[f32; 3]; 2],
    /// `normalTexture.scale` (1 for other textures).
    pub scale: f32,
}

impl TextureRef {
    /// Texture `texture` on `TEXCOORD_0` with the default sampler and no transform.
    pub fn new(texture: u32) -> Self {
        TextureRef {
            texture,
            tex_coord: 0,
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            filter: Filter::Linear,
            transform: IDENTITY,
            scale: 1.0,
        }
    }

    /// The transformed texture coordinates of `uv`.
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let m = &self.transform;
        Vec2::new(
            m[0][0] * uv.x + m[0][1] * uv.y + m[0][2],
            m[1][0] * uv.x + m[1][1] * uv.y + m[1][2],
        )
    }
}

/// The identity texture transform.
pub const IDENTITY: [[f32; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// `KHR_texture_transform`'s matrix T · R · S: uv' = offset + R(rotation) · (scale ⊙ uv), with
/// R = [[cos, sin], [−sin, cos]] as the extension defines it.
pub fn texture_transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> [[f32; 3]; 2] {
    let (s, c) = rotation.sin_cos();
    [
        [c * scale[0], s * scale[1], offset[0]],
        [-s * scale[0], c * scale[1], offset[1]],
    ]
}

/// The textures a material uses, each optional.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MaterialTextures {
    /// `baseColorTexture` (sRGB; rgb × baseColorFactor, a × its alpha).
    pub base_color: Option<TextureRef>,
    /// `metallicRoughnessTexture` (linear; metalness in B, roughness in G).
    pub metallic_roughness: Option<TextureRef>,
    /// `normalTexture` (linear, tangent space, with its `scale`).
    pub normal: Option<TextureRef>,
    /// `emissiveTexture` (sRGB; × emissiveFactor × emissiveStrength).
    pub emissive: Option<TextureRef>,
    /// `KHR_materials_transmission.transmissionTexture` (R).
    pub transmission: Option<TextureRef>,
    /// `KHR_materials_specular.specularTexture` (A).
    pub specular: Option<TextureRef>,
    /// `KHR_materials_specular.specularColorTexture` (sRGB rgb).
    pub specular_color: Option<TextureRef>,
}

/// The slots of [`MaterialTextures`] in the order the GPU keeps them (`TEX_*` in
/// `shaders/shared/textures.wgsl`), with whether each is sRGB-encoded.
pub const SLOTS: [(&str, bool); 7] = [
    ("baseColorTexture", true),
    ("metallicRoughnessTexture", false),
    ("normalTexture", false),
    ("emissiveTexture", true),
    ("transmissionTexture", false),
    ("specularTexture", false),
    ("specularColorTexture", true),
];

impl MaterialTextures {
    /// The slots in [`SLOTS`] order.
    pub fn slots(&self) -> [Option<&TextureRef>; 7] {
        [
            self.base_color.as_ref(),
            self.metallic_roughness.as_ref(),
            self.normal.as_ref(),
            self.emissive.as_ref(),
            self.transmission.as_ref(),
            self.specular.as_ref(),
            self.specular_color.as_ref(),
        ]
    }

    /// Whether any texture is used.
    pub fn any(&self) -> bool {
        self.slots().iter().any(Option::is_some)
    }
}

/// `alphaMode` with its cutoff.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum AlphaMode {
    /// Alpha is ignored.
    #[default]
    Opaque,
    /// A cut-out: rays pass where alpha < the cutoff (`alphaCutoff`, 0.5 by default).
    Mask(f32),
    /// Stochastic transparency: a ray passes with probability 1 − alpha.
    Blend,
}

/// Per-vertex attributes beside positions and normals, each empty or one per vertex.
#[derive(Clone, Debug, Default)]
pub struct VertexAttributes {
    /// `TEXCOORD_0`.
    pub uv0: Vec<Vec2>,
    /// `TEXCOORD_1`.
    pub uv1: Vec<Vec2>,
    /// `TANGENT`: xyz unit, w = ±1 the bitangent's sign (bitangent = w · normal × tangent).
    pub tangents: Vec<Vec4>,
    /// `COLOR_0` as linear RGBA (alpha 1 for a VEC3 accessor).
    pub colors: Vec<Vec4>,
}

/// The sRGB transfer function's inverse (IEC 61966-2-1): an 8-bit encoded value to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The texel index along an axis of `n` texels for integer coordinate `i`, wrapped.
pub fn wrap(i: i64, n: u32, mode: Wrap) -> u32 {
    let n = i64::from(n);
    (match mode {
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::MirroredRepeat => {
            let m = i.rem_euclid(2 * n);
            if m < n { m } else { 2 * n - 1 - m }
        }
        Wrap::ClampToEdge => i.clamp(0, n - 1),
    }) as u32
}

impl Texture {
    /// Texel (x, y) as floats in [0, 1], sRGB-decoded to linear (rgb) if `srgb`.
    pub fn texel(&self, x: u32, y: u32, srgb: bool) -> Vec4 {
        let t = self.texels[(y * self.width + x) as usize];
        let f = |v: u8| f32::from(v) / 255.0;
        let rgb = Vec3::new(f(t[0]), f(t[1]), f(t[2]));
        let rgb = if srgb {
            Vec3::new(
                srgb_to_linear(rgb.x),
                srgb_to_linear(rgb.y),
                srgb_to_linear(rgb.z),
            )
        } else {
            rgb
        };
        rgb.extend(f(t[3]))
    }

    /// The texture's value at `uv` (already transformed) through `r`'s sampler, decoded before
    /// filtering: what the kernels compute (`texture_sample` in `shaders/shared/textures.wgsl`).
    pub fn sample(&self, r: &TextureRef, uv: Vec2, srgb: bool) -> Vec4 {
        let (w, h) = (self.width, self.height);
        match r.filter {
            Filter::Nearest => {
                let x = wrap((uv.x * w as f32).floor() as i64, w, r.wrap_s);
                let y = wrap((uv.y * h as f32).floor() as i64, h, r.wrap_t);
                self.texel(x, y, srgb)
            }
            Filter::Linear => {
                let s = uv.x * w as f32 - 0.5;
                let t = uv.y * h as f32 - 0.5;
                let (i0, j0) = (s.floor(), t.floor());
                let (fx, fy) = (s - i0, t - j0);
                let (i0, j0) = (i0 as i64, j0 as i64);
                let x0 = wrap(i0, w, r.wrap_s);
                let x1 = wrap(i0 + 1, w, r.wrap_s);
                let y0 = wrap(j0, h, r.wrap_t);
                let y1 = wrap(j0 + 1, h, r.wrap_t);
                let top = self.texel(x0, y0, srgb).lerp(self.texel(x1, y0, srgb), fx);
                let bottom = self.texel(x0, y1, srgb).lerp(self.texel(x1, y1, srgb), fx);
                top.lerp(bottom, fy)
            }
        }
    }

    /// Decodes a PNG or JPEG image (by its content) to RGBA8; 16-bit images are reduced to
    /// 8 bits per channel.
    pub fn decode(name: &str, bytes: &[u8]) -> Result<Texture, String> {
        let format = image::guess_format(bytes).map_err(|e| e.to_string())?;
        if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
            return Err(format!(
                "{format:?} images are not supported (only PNG and JPEG)"
            ));
        }
        let img = image::load_from_memory_with_format(bytes, format).map_err(|e| e.to_string())?;
        let described = format!("{format:?} {:?}", img.color());
        let rgba = img.into_rgba8();
        let (width, height) = rgba.dimensions();
        Ok(Texture {
            name: name.to_owned(),
            width,
            height,
            texels: rgba.pixels().map(|p| p.0).collect(),
            format: described,
        })
    }
}

/// MikkTSpace tangents (xyz, w the bitangent sign) of a triangle list given corner by corner
/// (`positions`, `normals`, `uvs` of equal length, 3 per triangle), the v coordinate flipped
/// to MikkTSpace's v-up convention so that the bitangent points up the image, as a glTF
/// normal texture's +Y does. A corner the algorithm cannot give a tangent (a degenerate UV
/// layout) gets zero, which the kernels take as "no normal texture here".
pub fn mikktspace_tangents(positions: &[Vec3], normals: &[Vec3], uvs: &[Vec2]) -> Vec<Vec4> {
    struct Mikk<'a> {
        p: &'a [Vec3],
        n: &'a [Vec3],
        uv: &'a [Vec2],
        out: Vec<Vec4>,
    }
    impl bevy_mikktspace::Geometry for Mikk<'_> {
        fn num_faces(&self) -> usize {
            self.p.len() / 3
        }
        fn num_vertices_of_face(&self, _face: usize) -> usize {
            3
        }
        fn position(&self, face: usize, vert: usize) -> [f32; 3] {
            self.p[3 * face + vert].to_array()
        }
        fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
            self.n[3 * face + vert].to_array()
        }
        fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
            let uv = self.uv[3 * face + vert];
            [uv.x, 1.0 - uv.y]
        }
        fn set_tangent(
            &mut self,
            tangent: Option<bevy_mikktspace::TangentSpace>,
            face: usize,
            vert: usize,
        ) {
            if let Some(t) = tangent {
                self.out[3 * face + vert] = Vec4::from_array(t.tangent_encoded());
            }
        }
    }
    let mut mikk = Mikk {
        p: positions,
        n: normals,
        uv: uvs,
        out: vec![Vec4::ZERO; positions.len()],
    };
    // On failure (no triangles) every tangent stays zero.
    let _ = bevy_mikktspace::generate_tangents(&mut mikk);
    mikk.out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// sRGB decoding: 0.5 encoded is 0.214 linear, the ends stay put.
    #[test]
    fn srgb_decodes_half_to_0_214() {
        assert!((srgb_to_linear(0.5) - 0.2140).abs() < 1e-4);
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
    }

    /// Wrap modes on a 4-texel axis.
    #[test]
    fn wrap_modes_follow_the_specification() {
        let r: Vec<u32> = (-5..9).map(|i| wrap(i, 4, Wrap::Repeat)).collect();
        assert_eq!(r, [3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0]);
        let m: Vec<u32> = (-5..9).map(|i| wrap(i, 4, Wrap::MirroredRepeat)).collect();
        assert_eq!(m, [3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]);
        let c: Vec<u32> = (-2..6).map(|i| wrap(i, 4, Wrap::ClampToEdge)).collect();
        assert_eq!(c, [0, 0, 0, 1, 2, 3, 3, 3]);
    }

    /// On a quad in the xy plane (normal +Z) with u along +x and v down the image along −y,
    /// the tangent is +x and the bitangent (w · n × t) +y, up the image; mirroring u turns
    /// the tangent to −x and keeps the bitangent by flipping w.
    #[test]
    fn mikktspace_tangents_follow_u_and_the_image_up() {
        let p = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let n = [Vec3::Z; 6];
        let uv: Vec<Vec2> = p.iter().map(|q| Vec2::new(q.x, 1.0 - q.y)).collect();
        for (uv, tangent) in [
            (uv.clone(), Vec3::X),
            (
                uv.iter().map(|t| Vec2::new(1.0 - t.x, t.y)).collect(),
                -Vec3::X,
            ),
        ] {
            for t in mikktspace_tangents(&p, &n, &uv) {
                assert!((t.truncate() - tangent).length() < 1e-5, "{t}");
                let b = Vec3::Z.cross(t.truncate()) * t.w;
                assert!((b - Vec3::Y).length() < 1e-5, "bitangent {b}");
            }
        }
    }

    /// The transform of `KHR_texture_transform`'s own example: offset then rotation then
    /// scale, applied to a point.
    #[test]
    fn texture_transform_is_offset_rotation_scale() {
        let m = texture_transform([0.5, 0.25], std::f32::consts::FRAC_PI_2, [2.0, 3.0]);
        let r = TextureRef {
            transform: m,
            ..TextureRef::new(0)
        };
        // scale: (1, 1) → (2, 3); rotate by R = [[0, 1], [−1, 0]]: (3, −2); offset: (3.5, −1.75).
        let uv = r.apply(Vec2::ONE);
        assert!((uv - Vec2::new(3.5, -1.75)).length() < 1e-5, "{uv}");
    }
}
