// MovieDecoder (image_module.h): libavformat + libavcodec + libswscale, the libraries
// OpenImageIO's ffmpeg reader is built on and already loads into this module. Frames are
// decoded in order with frame threads, and the decoder is drained at the end of the stream.
// Conversion::Reader uses them the way that reader does for the pixels (same stream, same
// pixel-format mapping, same sws_getContext call, same buffer layout); Conversion::Tool the way
// the ffmpeg tool's automatic scaler does for `-pix_fmt rgb48le` (libavfilter's scale filter:
// bicubic, the frame's own pixel format, its tagged matrix and range).
extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/imgutils.h>
#include <libswscale/swscale.h>
}

#include <memory>
#include <string>

#include "tornado/core/image_module.h"

namespace tornado::imageio {
namespace {

std::string avError(int code) {
    char buf[AV_ERROR_MAX_STRING_SIZE] = {};
    av_strerror(code, buf, sizeof buf);
    return buf;
}

// OpenImageIO's mapping: the deprecated full-range YUVJ formats are converted as plain YUV
// (swscale then assumes limited range), and 10- and 12-bit YUV go to 16-bit RGB.
AVPixelFormat sourceFormat(AVPixelFormat f) {
    switch (f) {
    case AV_PIX_FMT_YUVJ420P: return AV_PIX_FMT_YUV420P;
    case AV_PIX_FMT_YUVJ422P: return AV_PIX_FMT_YUV422P;
    case AV_PIX_FMT_YUVJ444P: return AV_PIX_FMT_YUV444P;
    case AV_PIX_FMT_YUVJ440P: return AV_PIX_FMT_YUV440P;
    default: return f;
    }
}

bool sixteenBit(AVPixelFormat f) {
    switch (f) {
    case AV_PIX_FMT_YUV420P10BE: case AV_PIX_FMT_YUV420P10LE: case AV_PIX_FMT_YUV422P10BE:
    case AV_PIX_FMT_YUV422P10LE: case AV_PIX_FMT_YUV444P10BE: case AV_PIX_FMT_YUV444P10LE:
    case AV_PIX_FMT_YUV420P12BE: case AV_PIX_FMT_YUV420P12LE: case AV_PIX_FMT_YUV422P12BE:
    case AV_PIX_FMT_YUV422P12LE: case AV_PIX_FMT_YUV444P12BE: case AV_PIX_FMT_YUV444P12LE:
        return true;
    default: return false;
    }
}

class AvDecoder final : public MovieDecoder {
public:
    ~AvDecoder() override {
        sws_freeContext(tool_);
        sws_freeContext(sws_);
        av_frame_free(&frame_);
        av_packet_free(&packet_);
        avcodec_free_context(&codec_);
        avformat_close_input(&format_);
    }

    bool open(const std::string& path, int threads, std::string& error) {
        int rc = avformat_open_input(&format_, path.c_str(), nullptr, nullptr);
        if (rc < 0) return fail(error, "cannot open: " + avError(rc));
        if ((rc = avformat_find_stream_info(format_, nullptr)) < 0) return fail(error, "no stream info: " + avError(rc));
        for (unsigned i = 0; i < format_->nb_streams && stream_ < 0; ++i)
            if (format_->streams[i]->codecpar->codec_type == AVMEDIA_TYPE_VIDEO) stream_ = int(i);
        if (stream_ < 0) return fail(error, "no video stream");
        const AVCodecParameters* par = format_->streams[stream_]->codecpar;
        const AVCodec* codec = avcodec_find_decoder(par->codec_id);
        if (!codec) return fail(error, "no decoder for its codec");
        codec_ = avcodec_alloc_context3(codec);
        if (!codec_ || avcodec_parameters_to_context(codec_, par) < 0) return fail(error, "unsupported codec");
        codec_->thread_count = threads;
        codec_->thread_type = FF_THREAD_FRAME | FF_THREAD_SLICE;
        if ((rc = avcodec_open2(codec_, codec, nullptr)) < 0) return fail(error, "cannot open the decoder: " + avError(rc));
        const AVPixelFormat src = sourceFormat(codec_->pix_fmt);
        sixteen_ = sixteenBit(src);
        dst_ = sixteen_ ? AV_PIX_FMT_RGB48 : AV_PIX_FMT_RGB24;
        sws_ = sws_getContext(codec_->width, codec_->height, src, codec_->width, codec_->height, dst_, SWS_AREA,
                              nullptr, nullptr, nullptr);
        packet_ = av_packet_alloc();
        frame_ = av_frame_alloc();
        if (!sws_ || !packet_ || !frame_) return fail(error, "cannot set up the conversion to RGB");
        return true;
    }

    int width() const override { return codec_->width; }
    int height() const override { return codec_->height; }
    int bytesPerSample() const override { return sixteen_ ? 2 : 1; }

    bool next(void* rgb, Conversion conversion, std::string& error) override {
        error.clear();
        for (;;) {
            int rc = avcodec_receive_frame(codec_, frame_);
            if (rc == 0) return deliver(rgb, conversion, error);
            if (rc == AVERROR_EOF) return false;
            if (rc != AVERROR(EAGAIN)) return fail(error, "decoding failed: " + avError(rc));
            if (flushed_) return false;
            rc = av_read_frame(format_, packet_);
            if (rc < 0) {
                // End of the file (or of what can be read of it): drain the decoder.
                avcodec_send_packet(codec_, nullptr);
                flushed_ = true;
                continue;
            }
            if (packet_->stream_index == stream_) {
                rc = avcodec_send_packet(codec_, packet_);
                // A damaged packet is skipped as OpenImageIO's reader skips it.
                (void)rc;
            }
            av_packet_unref(packet_);
        }
    }

private:
    bool fail(std::string& error, const std::string& what) {
        error = what;
        return false;
    }

    bool deliver(void* rgb, Conversion conversion, std::string& error) {
        const bool sameShape = frame_->width == codec_->width && frame_->height == codec_->height &&
                               sourceFormat(AVPixelFormat(frame_->format)) == sourceFormat(codec_->pix_fmt);
        if (!sameShape) {
            av_frame_unref(frame_);
            return fail(error, "a frame changes size or pixel format mid-stream");
        }
        SwsContext* sws = conversion == Conversion::Tool ? toolScaler() : sws_;
        if (conversion != Conversion::None) {
            if (!sws) {
                av_frame_unref(frame_);
                return fail(error, "cannot set up the conversion to RGB");
            }
            uint8_t* data[4] = {};
            int linesize[4] = {};
            av_image_fill_arrays(data, linesize, static_cast<uint8_t*>(rgb),
                                 conversion == Conversion::Tool ? AV_PIX_FMT_RGB48 : dst_, codec_->width, codec_->height, 1);
            sws_scale(sws, frame_->data, frame_->linesize, 0, codec_->height, data, linesize);
        }
        av_frame_unref(frame_);
        return true;
    }

    // The scaler the ffmpeg tool inserts before `-pix_fmt rgb48le` (libavfilter's scale filter
    // with the tool's default flags, bicubic): the frame's own pixel format, the matrix it is
    // tagged with (BT.601 when untagged or unknown) and its range when tagged. Made for the
    // first frame that wants it; frames with other tags get their own.
    SwsContext* toolScaler() {
        const AVPixelFormat format = AVPixelFormat(frame_->format);
        if (tool_ && toolFormat_ == format && toolColorspace_ == frame_->colorspace && toolRange_ == frame_->color_range)
            return tool_;
        sws_freeContext(tool_);
        toolFormat_ = format;
        toolColorspace_ = frame_->colorspace;
        toolRange_ = frame_->color_range;
        tool_ = sws_getContext(codec_->width, codec_->height, format, codec_->width, codec_->height, AV_PIX_FMT_RGB48,
                               SWS_BICUBIC, nullptr, nullptr, nullptr);
        if (!tool_) return nullptr;
        int *inverse = nullptr, *table = nullptr, srcRange = 0, dstRange = 0, brightness = 0, contrast = 0, saturation = 0;
        sws_getColorspaceDetails(tool_, &inverse, &srcRange, &table, &dstRange, &brightness, &contrast, &saturation);
        const int colorspace = toolColorspace_ >= 1 && toolColorspace_ <= 7 ? int(toolColorspace_) : int(AVCOL_SPC_BT470BG);
        if (toolRange_ != AVCOL_RANGE_UNSPECIFIED) srcRange = toolRange_ == AVCOL_RANGE_JPEG;
        sws_setColorspaceDetails(tool_, sws_getCoefficients(colorspace), srcRange, table, dstRange, brightness, contrast,
                                 saturation);
        return tool_;
    }

    AVFormatContext* format_ = nullptr;
    AVCodecContext* codec_ = nullptr;
    SwsContext* sws_ = nullptr;   // Conversion::Reader
    SwsContext* tool_ = nullptr;  // Conversion::Tool, for toolFormat_ / toolColorspace_ / toolRange_
    AVPixelFormat toolFormat_ = AV_PIX_FMT_NONE;
    AVColorSpace toolColorspace_ = AVCOL_SPC_UNSPECIFIED;
    AVColorRange toolRange_ = AVCOL_RANGE_UNSPECIFIED;
    AVPacket* packet_ = nullptr;
    AVFrame* frame_ = nullptr;
    AVPixelFormat dst_ = AV_PIX_FMT_RGB24;
    int stream_ = -1;
    bool sixteen_ = false, flushed_ = false;
};

}  // namespace

std::unique_ptr<MovieDecoder> decodeMovie(const std::string& path, int threads, std::string& error) {
    auto d = std::make_unique<AvDecoder>();
    if (!d->open(path, threads, error)) return nullptr;
    return d;
}

}  // namespace tornado::imageio
