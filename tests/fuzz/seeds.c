/* tests/fuzz/seeds.c - writes small seed inputs for the fuzz targets into DIR/<target>/.
 * usage: seeds DIR   (run by tests/fuzz/run.sh) */
#include "io_samples.h"
#include <sys/stat.h>

static void save(const char *dir, const char *t, const char *name, const void *p, size_t n)
{
    char path[1024];
    FILE *f;
    snprintf(path, sizeof(path), "%s/%s", dir, t);
    mkdir(path, 0777);
    snprintf(path, sizeof(path), "%s/%s/%s", dir, t, name);
    f = fopen(path, "wb");
    if (!f) return;
    fwrite(p, 1, n, f);
    fclose(f);
}
static void save_s(const char *dir, const char *t, const char *name, const char *s) { save(dir, t, name, s, strlen(s)); }

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "build/fuzz/seeds";
    int enc, t;
    char name[64];
    mkdir(dir, 0777);
    for (enc = 0; enc < 3; ++enc) {
        sb b = {0, 0, 0};
        int i;
        sb_printf(&b, "ply\nformat %s 1.0\ncomment seed\nobj_info x\nelement vertex 3\n", sample_enc_name[enc]);
        for (t = 0; t < 8; ++t) sb_printf(&b, "property %s p%d\n", t & 1 ? sample_type_alias[t] : sample_type_name[t], t);
        sb_printf(&b, "property float x\nproperty double y\nproperty float z\nproperty int label\n"
                      "element face 2\nproperty list uchar int vertex_indices\nproperty uchar flags\n"
                      "element extra 1\nproperty list ushort double stuff\nend_header\n");
        for (i = 0; i < 3; ++i) {
            for (t = 0; t < 8; ++t) sb_ply_value(&b, t, 1 + i + t, enc);
            sb_ply_value(&b, 6, 0.5 * i, enc); sb_ply_value(&b, 7, 1.25 * i, enc); sb_ply_value(&b, 6, -i, enc);
            sb_ply_value(&b, 4, i, enc);
            if (!enc) sb_printf(&b, "\n");
        }
        for (i = 0; i < 2; ++i) {
            sb_ply_value(&b, 1, 3, enc); sb_ply_value(&b, 4, 0, enc); sb_ply_value(&b, 4, 1 + i, enc);
            sb_ply_value(&b, 4, 2 - i, enc); sb_ply_value(&b, 1, 7, enc);
            if (!enc) sb_printf(&b, "\n");
        }
        sb_ply_value(&b, 3, 2, enc); sb_ply_value(&b, 7, 1.5, enc); sb_ply_value(&b, 7, 2.5, enc);
        snprintf(name, sizeof(name), "seed_%s.ply", sample_enc_name[enc]);
        save(dir, "ply", name, b.p, b.n);
        sb_free(&b);
    }
    save_s(dir, "ply", "small.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                                    "property float z\nend_header\n1 2 3\n4 5 nan\n");
    save_s(dir, "obj", "a.obj", "# c\nmtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
                                "g roof\nf 1 2 3\nf 1/1 3/1 4/1\ng wall\nf -4//1 -3//1 -2//1 -1//1\nusemtl x\ns off\n");
    save_s(dir, "obj", "b.obj", "v 1e3 2.5 -3\nv 4 5 6\nv 7 8 9\nf 1/2/3 2/3/4 3/4/5\n");
    save_s(dir, "xyz", "a.xyz", "# x y z\n1 2 3\n4.5 5.5 6.5\n-1e3 2e-3 0\n");
    save_s(dir, "xyz", "b.xyz", "1,2,3,0,0,1\n4;5;6;0;1;0\n7 8 9 1 0 0 # c\n");
    save_s(dir, "segtext", "a.txt", "# segments\n0 0 1 1\n1.5 -2 3e2 4 # c\n\n-0.125 7 8 9\n");
    save_s(dir, "geojson", "fc.geojson",
           "{\"type\": \"FeatureCollection\", \"crs\": {\"type\": \"name\", \"properties\": {\"name\": \"EPSG:28992\"}},\n"
           " \"features\": [\n"
           "  {\"type\": \"Feature\", \"id\": \"a\\u00e9\\ud83d\\ude00\", \"properties\": {\"h\": 1.5e1, \"n\": null, \"l\": [true, false, \"x\"]},\n"
           "   \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[0, 0, 1], [10, 0, 1], [10, 10, 1], [0, 10, 1], [0, 0, 1]],\n"
           "                                                      [[2, 2], [2, 4], [4, 4], [4, 2], [2, 2]]]}},\n"
           "  {\"type\": \"Feature\", \"id\": 7, \"geometry\": {\"type\": \"MultiPolygon\", \"coordinates\":\n"
           "   [[[[10, 0], [20, 0], [20, 10], [10, 10], [10, 0]]], [[[30, 0], [31, 0], [31, 1], [30, 0]]]]}, \"properties\": null},\n"
           "  {\"type\": \"Feature\", \"geometry\": {\"type\": \"Polygon\", \"coordinates\": [[[-1.5e-3, 2E+2], [1, 2], [3, -4.25], [-1.5e-3, 2E+2]]]}}\n"
           " ]}\n");
    save_s(dir, "geojson", "feature.geojson",
           "{\"type\":\"Feature\",\"id\":\"a\",\"properties\":{},\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[[0,0],[1,0],[0,1],[0,0]]]}}");
    save_s(dir, "geojson", "bare.geojson", "{\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]],\"type\":\"Polygon\"}");
    save_s(dir, "geojson", "dup.geojson",
           "{\"type\":\"FeatureCollection\",\"features\":[{\"type\":\"Feature\",\"id\":\"x\",\"geometry\":{\"type\":\"Polygon\","
           "\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]]}},{\"type\":\"Feature\",\"id\":\"x\",\"geometry\":{\"type\":\"Polygon\","
           "\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]]}},{\"type\":\"Feature\",\"id\":\"x~1\",\"geometry\":{\"type\":\"Polygon\","
           "\"coordinates\":[[[0,0],[1,0],[1,1],[0,0]]]}}]}");
    save_s(dir, "geojson", "bad.geojson", "{\"type\":\"Point\",\"coordinates\":[1e400, 2]}");
    {
        double xyz[9] = {500001.5, 5000002.25, 101.0, 500003.0, 5000004.0, 99.5, 499999.0, 4999999.0, 100.0};
        unsigned char cls[3] = {2, 6, 9};
        int v, f;
        for (v = 0; v <= 4; ++v)
            for (f = 0; f <= 10; ++f) {
                sb b = {0, 0, 0};
                if ((v < 4 && f > 5) || (v < 2 && f > 1)) continue;
                sample_las(&b, v, f, 3, xyz, cls, 0, v == 4 && f >= 6 ? 0 : 3, 3);
                snprintf(name, sizeof(name), "v1%d_f%d.las", v, f);
                save(dir, "las", name, b.p, b.n);
                sb_free(&b);
            }
    }
    { /* a coordinate system's units: GeoTIFF keys, and WKT */
        static const char wkt[] = "COMPD_CS[\"x\",PROJCS[\"y\",GEOGCS[\"g\",UNIT[\"degree\",0.0174532925199433]],"
                                  "UNIT[\"foot\",0.3048]],VERT_CS[\"v\",UNIT[\"US survey foot\",0.304800609601219]]]";
        sb v = {0, 0, 0}, b = {0, 0, 0};
        sample_geokeys(&v, 3076, 9002, 4099, 9001);
        sample_vlr_head(&v, "LASF_Projection", 2112, sizeof wkt);
        sb_put(&v, wkt, sizeof wkt);
        sample_las_vlrs(&b, v.p, v.n, 2);
        save(dir, "las", "units.las", b.p, b.n);
        sb_free(&b);
        sb_free(&v);
    }
    { /* pipeline: a flat-roofed box on flat ground as points (mode 0), a few segments (mode 1),
       * generated scenes (mode 2); see fuzz_pipeline.c for the layout */
        sb b = {0, 0, 0};
        unsigned char hd[12] = {0, 6, 0, 128, 100, 60, 90, 10, 20, 40, 0, 0};
        int i, j;
        sb_put(&b, hd, 10);
        for (i = 0; i < 40; ++i)
            for (j = 0; j < 40; ++j) {
                int in = i >= 10 && i < 30 && j >= 12 && j < 28;
                sb_u16(&b, (unsigned)(uint16_t)(int16_t)(i * 4)); sb_u16(&b, (unsigned)(uint16_t)(int16_t)(j * 4));
                sb_u16(&b, (unsigned)(uint16_t)(int16_t)(in ? 100 : 0));
            }
        save(dir, "pipeline", "box.bin", b.p, b.n);
        sb_free(&b);
        {
            sb c = {0, 0, 0};
            unsigned char h1[6] = {1, 0, 20, 100, 50, 30};
            static const int seg[6][4] = {{0, 0, 100, 2}, {0, 50, 100, 52}, {10, -20, 12, 80}, {60, -20, 58, 80},
                                          {20, 20, 40, 21}, {30, 10, 31, 60}};
            sb_put(&c, h1, 6);
            for (i = 0; i < 6; ++i)
                for (j = 0; j < 4; ++j) sb_u16(&c, (unsigned)(uint16_t)(int16_t)seg[i][j]);
            save(dir, "pipeline", "segments.bin", c.p, c.n);
            sb_free(&c);
        }
        for (i = 0; i < 4; ++i) {
            unsigned char g[16] = {2, 0, 0, 128, 100, 60, 90, 10, 20, 7, 1, 0, 128, 40, 30, 20};
            g[1] = (unsigned char)(i & 1); g[2] = (unsigned char)(i * 3); g[9] = (unsigned char)(11 + i);
            snprintf(name, sizeof(name), "synth%d.bin", i);
            save(dir, "pipeline", name, g, sizeof g);
        }
    }
    return 0;
}
