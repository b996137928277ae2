#version 330 core

in vec3 iPosView;
in vec3 iNormalView;

uniform mat4 viewMatrix;

// Material properties.
uniform vec3 Ka;
uniform vec3 Kd;
uniform vec3 Ks;
uniform float Ns;

// Light data.
uniform vec3 ambientLight;
uniform vec3 dirLightDir;
uniform vec3 dirLightRadiance;
uniform vec3 pointLightPos;
uniform vec3 pointLightIntensity;
uniform vec3 spotLightPos;
uniform vec3 spotLightDir;
uniform vec3 spotLightIntensity;
uniform float spotLightTotalWidth;    // degrees from the axis: no light outside
uniform float spotLightFalloffStart;  // degrees from the axis: full light inside

out vec4 FragColor;

// pow(x, 0) is 1 for every x, as the lecture's max(0, cos)^n is; GLSL leaves pow(0, 0)
// undefined (lavapipe returns 0) and real MTL files contain `Ns 0`, so say it explicitly.
float SpecPow(float x, float n)
{
    return n == 0.0 ? 1.0 : pow(x, n);
}

vec3 Diffuse(vec3 Kd, vec3 I, vec3 N, vec3 lightDir)
{
    return Kd * I * max(0.0, dot(N, lightDir));
}

vec3 Specular(vec3 Ks, vec3 I, vec3 N, vec3 lightDir, vec3 viewDir, float Ns)
{
    vec3 R = 2.0 * dot(N, lightDir) * N - lightDir;
    return Ks * I * SpecPow(max(0.0, dot(viewDir, R)), Ns);
}

void main()
{
    // Interpolated normals are no longer unit length.
    vec3 N = normalize(iNormalView);
    vec3 V = normalize(-iPosView);

    vec3 color = Ka * ambientLight;

    // Directional light.
    vec3 L = normalize((viewMatrix * vec4(-dirLightDir, 0.0)).xyz);
    color += Diffuse(Kd, dirLightRadiance, N, L) + Specular(Ks, dirLightRadiance, N, L, V, Ns);

    // Point light, with 1/d^2 attenuation.
    vec4 tmpPos = viewMatrix * vec4(pointLightPos, 1.0);
    vec3 lightPos = tmpPos.xyz / tmpPos.w;
    // 1/d^2 grows without bound at the light: floor d^2 at 1e-4 as Filament does, and take
    // L = N where the light sits exactly on the point (normalize(0) is NaN).
    vec3 toLight = lightPos - iPosView;
    float d2 = dot(toLight, toLight);
    L = d2 > 0.0 ? toLight * inversesqrt(d2) : N;
    vec3 radiance = pointLightIntensity / max(d2, 1e-4);
    color += Diffuse(Kd, radiance, N, L) + Specular(Ks, radiance, N, L, V, Ns);

    // Spot light: a point light limited to a cone, with pbrt's smooth falloff between
    // FalloffStart (full) and TotalWidth (none).
    tmpPos = viewMatrix * vec4(spotLightPos, 1.0);
    vec3 spotPos = tmpPos.xyz / tmpPos.w;
    vec3 spotAxis = normalize((viewMatrix * vec4(spotLightDir, 0.0)).xyz);
    toLight = spotPos - iPosView;
    d2 = dot(toLight, toLight);
    L = d2 > 0.0 ? toLight * inversesqrt(d2) : N;
    float cosTheta = dot(-L, spotAxis);
    float cosTotal = cos(radians(spotLightTotalWidth));
    float cosStart = cos(radians(spotLightFalloffStart));
    // smoothstep(e0, e1, x) is undefined for e0 >= e1: with FalloffStart = TotalWidth the
    // cone has a hard edge.
    float falloff = cosStart > cosTotal ? smoothstep(cosTotal, cosStart, cosTheta)
                                        : (cosTheta < cosTotal ? 0.0 : 1.0);
    radiance = spotLightIntensity * falloff / max(d2, 1e-4);
    color += Diffuse(Kd, radiance, N, L) + Specular(Ks, radiance, N, L, V, Ns);
    FragColor = vec4(color, 1.0);
}
