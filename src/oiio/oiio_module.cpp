// libtornadovdb_oiio.so: every OpenImageIO call of tornadovdb (see image_module.h). Loaded with
// dlopen; exports one C entry point that returns the module table.
#include <OpenImageIO/imageio.h>

#include "tornado/core/image_module.h"

namespace tornado::imageio {

// movie_decoder.cpp
std::unique_ptr<MovieDecoder> decodeMovie(const std::string& path, int threads, std::string& error);

namespace {

class OiioReader final : public Reader {
public:
    explicit OiioReader(std::unique_ptr<OIIO::ImageInput> in) : in_(std::move(in)) {
        const OIIO::ImageSpec& s = in_->spec();
        spec_.width = s.width;
        spec_.height = s.height;
        spec_.channels = s.nchannels;
        spec_.subimages = s.get_int_attribute("oiio:subimages", 0);
        spec_.format = in_->format_name();
        spec_.bitsPerSample = int(s.format.size()) * 8;
        spec_.channelNames = s.channelnames;
        if (const OIIO::ParamValue* rate = s.find_attribute("FramesPerSecond")) {
            if (rate->type() == OIIO::TypeRational) {
                const int* r = static_cast<const int*>(rate->data());
                if (r[1] != 0 && r[0] > 0) spec_.fps = double(r[0]) / double(r[1]);
            } else {
                spec_.fps = s.get_float_attribute("FramesPerSecond", 0.f);
            }
        }
        for (const OIIO::ParamValue& p : s.extra_attribs) {
            const OIIO::TypeDesc t = p.type();
            const std::string name = p.name().string();
            if (t == OIIO::TypeDesc::TypeString)
                spec_.strings[name] = p.get_string();
            else if (t == OIIO::TypeDesc::TypeFloat)
                spec_.floats[name] = p.get_float();
            else if (t == OIIO::TypeDesc::TypeInt)
                spec_.floats[name] = float(p.get_int());
            else if (t == OIIO::TypeDesc::TypeMatrix44)
                spec_.matrices[name].assign(static_cast<const float*>(p.data()), static_cast<const float*>(p.data()) + 16);
        }
    }
    const Spec& spec() const override { return spec_; }
    bool hasSubimage(int index) override { return in_->seek_subimage(index, 0); }
    bool readFloat(int index, int channels, float* out, std::string& error) override {
        if (index != in_->current_subimage() && !in_->seek_subimage(index, 0)) {
            error = "cannot seek to subimage " + std::to_string(index) + " " + in_->geterror();
            return false;
        }
        if (!in_->read_image(index, 0, 0, channels, OIIO::TypeDesc::FLOAT, out)) {
            error = in_->geterror();
            return false;
        }
        return true;
    }
    bool readByte(uint8_t* out, std::string& error) override {
        if (!in_->read_image(0, 0, 0, 1, OIIO::TypeDesc::UINT8, out)) {
            error = in_->geterror();
            return false;
        }
        return true;
    }

private:
    std::unique_ptr<OIIO::ImageInput> in_;
    Spec spec_;
};

std::unique_ptr<Reader> openImage(const std::string& path, std::string& error) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) {
        error = OIIO::geterror();
        return nullptr;
    }
    return std::make_unique<OiioReader>(std::move(in));
}

bool write8(const std::string& path, const std::string& formatPath, const void* pixels, bool isFloat, int width,
            int height, int channels, int compressionLevel, int pngFilter, std::string& error) {
    auto out = OIIO::ImageOutput::create(formatPath);
    if (!out) {
        error = "no image writer for this extension";
        return false;
    }
    OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
    if (compressionLevel >= 0) spec.attribute("png:compressionLevel", compressionLevel);
    if (pngFilter >= 0) spec.attribute("png:filter", pngFilter);
    if (!out->open(path, spec) || !out->write_image(isFloat ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8, pixels)) {
        error = out->geterror();
        out->close();
        return false;
    }
    if (!out->close()) {
        error = out->geterror();
        return false;
    }
    return true;
}

const Module kModule{kAbi, &openImage, &write8, &decodeMovie};

}  // namespace
}  // namespace tornado::imageio

extern "C" __attribute__((visibility("default"))) const tornado::imageio::Module* tornadovdb_image_module() {
    return &tornado::imageio::kModule;
}
