/* test_lights.c — host/lights.c's marks of the spheres around each light, no device: a sphere
 * holds a light (SnLight.inside, which lets shadow rays from inside it leave it out) only when the
 * light's bounding sphere lies strictly inside it, past a margin; touching, overlapping or merely
 * containing the light's centre is not enough, the light itself is never marked, and a capped
 * light is judged by its bounding sphere. */
#include <string.h>

#include "check.h"
#include "lights.h"
#include "scene.h"

static const char scene[] =
    "{\"camera\": {\"position\": [0, 0, 50], \"look_at\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 40},\n"
    " \"image\": {\"width\": 8, \"height\": 8}, \"render\": {\"spp\": 1, \"max_depth\": 4, \"seed\": 0},\n"
    " \"materials\": {\"wall\": {\"type\": \"diffuse\", \"color\": [0.5, 0.5, 0.5]},\n"
    "                 \"lamp\": {\"type\": \"emitter\", \"emission\": [1, 1, 1]}},\n"
    " \"objects\": [\n"
    "  {\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 100, \"material\": \"wall\"},\n"       /* 0: holds both */
    "  {\"type\": \"sphere\", \"center\": [0, 50, 0], \"radius\": 1, \"material\": \"lamp\"},\n"        /* 1: the light */
    "  {\"type\": \"sphere\", \"center\": [0, 0, 0], \"radius\": 10, \"material\": \"wall\"},\n"        /* 2: far from it */
    "  {\"type\": \"sphere\", \"center\": [0, 50.5, 0], \"radius\": 1.5, \"material\": \"wall\"},\n"    /* 3: touches it inside */
    "  {\"type\": \"sphere\", \"center\": [0, 50, 0], \"radius\": 2, \"material\": \"wall\"},\n"        /* 4: holds it */
    "  {\"type\": \"sphere\", \"center\": [0, 49, 0], \"radius\": 1.5, \"material\": \"wall\"},\n"      /* 5: overlaps it */
    "  {\"type\": \"plane\", \"point\": [0, -100, 0], \"normal\": [0, 1, 0], \"material\": \"wall\"},\n"
    "  {\"type\": \"cylinder\", \"from\": [0, -60, 0], \"to\": [0, -40, 0], \"radius\": 5, \"material\": \"lamp\"},\n"
    "  {\"type\": \"sphere\", \"center\": [0, -50, 0], \"radius\": 10.5, \"material\": \"wall\"},\n"   /* 6: its bound is 11.2 */
    "  {\"type\": \"sphere\", \"center\": [0, -50, 0], \"radius\": 11.5, \"material\": \"wall\"}\n"    /* 7: holds it */
    " ]}\n";

int main(void)
{
    SnScene s;
    char err[256];
    REQUIRE(sn_scene_load_buffer("lights.json", scene, strlen(scene), &s, err, sizeof err) == 0, "scene: %s", err);
    SnLightSet ls;
    REQUIRE(sn_lights_build(&s, &ls) == 0, "lights");
    REQUIRE(ls.n == 2, "%d lights, want 2", ls.n);
    for (int i = 0; i < ls.n; ++i) {
        sn_uint want = ls.lights[i].kind == SN_PRIM_SPHERE ? (1u << 0) | (1u << 4) : (1u << 0) | (1u << 7);
        CHECK(ls.lights[i].inside == want, "light %d (kind %u): spheres around it 0x%x, want 0x%x", i,
              ls.lights[i].kind, ls.lights[i].inside, want);
    }
    sn_lights_free(&ls);
    sn_scene_free(&s);
    return th_exit_status();
}
